#!/usr/bin/env python3
"""Builds the Blender extension zip: the mocapdb wheel (maturin, unless --wheel names one),
the add-on's files, and a manifest whose `wheels` lists the wheel.

    python3 python/blender/build.py            # writes target/blender/mocapdb-<version>.zip

Install the zip in Blender 4.2+ with Edit > Preferences > Get Extensions > Install from
Disk (or drag it onto Blender). Needs `maturin` on PATH unless --wheel is given.
"""

import argparse
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = os.path.join(HERE, "mocapdb_blender")
REPO = os.path.dirname(os.path.dirname(HERE))


def build_wheel(out_dir):
    """Builds the wheel with maturin into `out_dir` and returns its path."""
    maturin = shutil.which("maturin")
    if maturin is None:
        sys.exit("build.py: maturin is not on PATH (pip install maturin), or pass --wheel")
    manifest = os.path.join(REPO, "python", "Cargo.toml")
    subprocess.run([maturin, "build", "--quiet", "--release", "-m", manifest, "-o", out_dir], check=True)
    wheels = glob.glob(os.path.join(out_dir, "mocapdb-*.whl"))
    if len(wheels) != 1:
        sys.exit(f"build.py: expected one wheel in {out_dir}, found {wheels}")
    return wheels[0]


def manifest_with(wheel_name):
    """The manifest's text with `wheels` listing `wheel_name`, and its version."""
    with open(os.path.join(ADDON, "blender_manifest.toml"), encoding="utf8") as f:
        text = f.read()
    text, n = re.subn(r"(?m)^wheels = \[.*\]$", f'wheels = ["./wheels/{wheel_name}"]', text)
    version = re.search(r'(?m)^version = "([^"]+)"$', text)
    if n != 1 or version is None:
        sys.exit("build.py: blender_manifest.toml lacks its `wheels = [...]` or `version` line")
    return text, version.group(1)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--wheel", help="use this mocapdb wheel instead of building one")
    parser.add_argument("--out", default=os.path.join(REPO, "target", "blender"), help="output folder")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        wheel = args.wheel or build_wheel(tmp)
        name = os.path.basename(wheel)
        manifest, version = manifest_with(name)
        path = os.path.join(args.out, f"mocapdb-{version}.zip")
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("blender_manifest.toml", manifest)
            for f in sorted(os.listdir(ADDON)):
                if f.endswith(".py"):
                    z.write(os.path.join(ADDON, f), f)
            z.write(wheel, f"wheels/{name}")
    print(path)


if __name__ == "__main__":
    main()
