#!/usr/bin/env bash
# Installs MuJoCo 3.17.0's shared library into third_party/mujoco/lib (git-ignored), from the
# PyPI wheel `mujoco==3.17.0`, whose libmujoco.so.3.17.0 links only libc/libm/libdl/libpthread/librt.
# Idempotent: returns at once when the library is already there.
# A user with their own MuJoCo 3.17.0 sets MUJOCO_DYNAMIC_LINK_DIR to its lib/ folder and skips this.
set -euo pipefail
version=3.17.0
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
lib_dir="$root/third_party/mujoco/lib"
lib="$lib_dir/libmujoco.so.$version"

if [ -f "$lib" ] && [ -L "$lib_dir/libmujoco.so" ]; then
    exit 0
fi

python=${PYTHON:-python3}
command -v "$python" >/dev/null || { echo "setup-mujoco: need python3 with pip to fetch the mujoco==$version wheel" >&2; exit 1; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "setup-mujoco: fetching the mujoco==$version wheel from PyPI (~27 MB)"
"$python" -m pip download --quiet --no-deps --only-binary=:all: "mujoco==$version" -d "$tmp"
wheel=$(ls "$tmp"/mujoco-"$version"-*.whl)
mkdir -p "$lib_dir"
"$python" - "$wheel" "$lib_dir" "$version" <<'PY'
import sys, zipfile, os
wheel, out, version = sys.argv[1:]
name = f"mujoco/libmujoco.so.{version}"
with zipfile.ZipFile(wheel) as z, z.open(name) as src, open(os.path.join(out, os.path.basename(name)) + ".part", "wb") as dst:
    dst.write(src.read())
PY
mv "$lib.part" "$lib"
ln -sfn "libmujoco.so.$version" "$lib_dir/libmujoco.so"
echo "setup-mujoco: installed $lib"
