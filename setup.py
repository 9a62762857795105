"""Package layout only (metadata lives in pyproject.toml).

The top-level folders ``templates/``, ``schemas/``, ``robots/`` and ``scenes/`` stay where
the product defines them and ship as package data: each is mapped onto a package name
under ``openral_cfg.bundled`` (pyproject's static tables cannot add mapped packages to
the ones ``find_packages`` discovers, hence this file).
"""

import atexit
import shutil
import tempfile

from setuptools import find_packages, setup

BUNDLED = {f"openral_cfg.bundled.{name}": name
           for name in ("templates", "schemas", "robots", "scenes")}

# setuptools builds in the source tree: bdist_wheel stages the files in ./build and
# egg_info writes ./openral_cfg.egg-info, which `pip install .` then leaves behind in the
# checkout. Both go to one temporary folder, removed when the build process exits.
SCRATCH = tempfile.mkdtemp(prefix="openral-cfg-build-")
atexit.register(shutil.rmtree, SCRATCH, True)

setup(
    packages=[*find_packages(include=["openral_cfg", "openral_cfg.*"]), *BUNDLED],
    package_dir=BUNDLED,
    # The .msg definitions openral_cfg.msgs registers (issue 11).
    package_data={**{name: ["*", "**/*"] for name in BUNDLED},
                  "openral_cfg.msgs": ["msg/*/*.msg"]},
    include_package_data=False,
    options={"build": {"build_base": f"{SCRATCH}/build"}, "egg_info": {"egg_base": SCRATCH}},
)
