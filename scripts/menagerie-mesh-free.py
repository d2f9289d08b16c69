#!/usr/bin/env python3
"""Mesh-free copies of MuJoCo Menagerie's Unitree A1 and Go2, for sim-to-sim evaluation.

    scripts/menagerie-mesh-free.py MENAGERIE_CHECKOUT OUT_DIR

writes OUT_DIR/unitree_a1/{a1.xml,scene.xml} and OUT_DIR/unitree_go2/{go2.xml,scene.xml}
(where the checkout has them): every visual geom (class "visual", or a mesh geom that cannot
collide) is left out, and with them the mesh and file texture assets and the materials that
used those textures, so the models load without Menagerie's asset files. Every collision geom
and every body's explicit inertial stay, so the dynamics are Menagerie's. The copies are not
committed (Menagerie's files are its own): make them from a checkout of
https://github.com/google-deepmind/mujoco_menagerie, then evaluate with
`modskill eval --run RUN --model OUT_DIR/unitree_a1/scene.xml`.
"""

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROBOTS = {"unitree_a1": "a1.xml", "unitree_go2": "go2.xml"}


def visual_classes(root):
    """Default classes whose geoms cannot collide (contype = conaffinity = 0)."""
    classes = set()
    for default in root.iter("default"):
        geom = default.find("geom")
        name = default.get("class")
        if name and geom is not None and geom.get("contype") == "0" and geom.get("conaffinity") == "0":
            classes.add(name)
    return classes


def strip(root):
    visual = visual_classes(root) | {"visual"}
    for parent in list(root.iter()):
        for geom in list(parent.findall("geom")):
            if geom.get("class") in visual or geom.get("mesh") is not None:
                parent.remove(geom)
    removed_textures = set()
    for asset in root.findall("asset"):
        for child in list(asset):
            if child.tag == "mesh" or (child.tag in ("texture", "hfield", "skin") and child.get("file")):
                removed_textures.add(child.get("name") or Path(child.get("file", "")).stem)
                asset.remove(child)
        for material in list(asset.findall("material")):
            if material.get("texture") in removed_textures:
                asset.remove(material)
    for compiler in root.findall("compiler"):
        for key in ("meshdir", "texturedir", "assetdir"):
            compiler.attrib.pop(key, None)
    for default in root.iter("default"):
        geom = default.find("geom")
        if geom is not None and geom.get("type") == "mesh":
            default.remove(geom)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    checkout, out = Path(sys.argv[1]), Path(sys.argv[2])
    written = 0
    for folder, robot in ROBOTS.items():
        source = checkout / folder
        if not (source / robot).exists():
            print(f"skipped {folder}: no {source / robot}")
            continue
        (out / folder).mkdir(parents=True, exist_ok=True)
        for name in (robot, "scene.xml"):
            tree = ET.parse(source / name)
            strip(tree.getroot())
            ET.indent(tree)
            tree.write(out / folder / name, encoding="unicode")
            written += 1
        print(f"written {out / folder}/{{{robot},scene.xml}}")
    if written == 0:
        sys.exit(f"{checkout} holds neither unitree_a1/a1.xml nor unitree_go2/go2.xml: not a Menagerie checkout")


if __name__ == "__main__":
    main()
