# test case valid/minimal: findings in expected.txt
schema_version: 1
name: minimal
embodiment_kind: other
