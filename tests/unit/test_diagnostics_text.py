"""Text from a hostile file cannot forge a diagnostic line or drive the terminal."""

from __future__ import annotations

from openral_cfg.diagnostics import diag, format_text, printable


def test_control_and_format_characters_are_escaped() -> None:
    d = diag("OR201", "unknown key 'dup\nFAKE.yaml:1:1: OR000 ok \x1b[2J\u202e'",
             path="robots/a\nb/robot.yaml", hint="did you mean\r'x'?")
    text = format_text(d)
    assert text.count("\n") == 1  # the head line and the hint line, nothing injected
    assert "\x1b" not in text and "\u202e" not in text and "\r" not in text
    assert "\\n" in text and "\\x1b" in text and "\\u202e" in text


def test_ordinary_unicode_stays_readable() -> None:
    assert printable("café ✓ 日本 -- fine") == "café ✓ 日本 -- fine"
