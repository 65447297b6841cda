"""Build the installable zip: python -m scripts.build_extension [--out dist]

The zip holds one top folder pvred_blender/ (__init__.py with bl_info, blender_manifest.toml,
LICENSE, COPYING, the numpy core, the bundled models and samples): Blender 4.2+ installs it as an extension,
3.4+ as a legacy add-on, which needs that top folder (a zip with __init__.py at its root unpacks
as a loose addons/__init__.py). Written atomically.
"""
import argparse
import os
import re
import zipfile

from pvred_blender.core.atomic import atomic_path

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = os.path.join(ROOT, "pvred_blender")
SKIP_DIRS = {"__pycache__"}
SKIP_SUFFIXES = (".pyc", ".tmp", ".tmp.npz")


def version():
    text = open(os.path.join(ROOT, "blender_manifest.toml")).read()
    return re.search(r'^version\s*=\s*"([^"]+)"', text, re.M).group(1)


def build(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"pvred_blender-{version()}.zip")
    with atomic_path(path) as temporary, zipfile.ZipFile(temporary, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(os.path.join(ROOT, "blender_manifest.toml"), "pvred_blender/blender_manifest.toml")
        for name in ("LICENSE", "COPYING"):  # the code's and the models' licences, the GPL's full text
            z.write(os.path.join(ROOT, name), f"pvred_blender/{name}")
        for folder, dirs, files in os.walk(PACKAGE):
            dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.startswith("."))
            for name in sorted(files):
                if name.endswith(SKIP_SUFFIXES) or name.startswith("."):
                    continue
                full = os.path.join(folder, name)
                z.write(full, os.path.join("pvred_blender", os.path.relpath(full, PACKAGE)))
    return path


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m scripts.build_extension")
    p.add_argument("--out", default=os.path.join(ROOT, "dist"))
    a = p.parse_args(argv)
    print(build(a.out))


if __name__ == "__main__":
    main()
