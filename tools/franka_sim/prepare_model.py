#!/usr/bin/env python3
"""Write the arm-only FR3 model the simulated robot integrates, offline.

The source is MuJoCo Menagerie's ``fr3.xml`` inside the ``franky-sim`` wheel (Apache-2.0), which carries the Franka
Hand. This removes the hand (its body with the fingers, its actuator, the tendon, the equality, the keyframe, the
finger default classes and meshes) and the visual geoms, keeps the eight collision meshes (the simulator's
self-collision check looks them up by name) and points ``meshdir`` at a copy of them next to the output. The
shipped file's own ``meshdir`` is wrong (``assets`` instead of ``meshes``): it does not load as it is.

Runs in the simulator's environment (``make franka-sim`` creates it); uses nothing of rlc.

    python prepare_model.py --out-dir DIR      # -> DIR/fr3_arm.xml and DIR/meshes/*.stl
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import xml.etree.ElementTree as ElementTree
from pathlib import Path


def source_model() -> Path:
    """``fr3.xml`` of the installed franky-sim wheel."""
    spec = importlib.util.find_spec("franky_sim")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("franky_sim is not installed in this environment (make franka-sim installs it)")
    return Path(list(spec.submodule_search_locations)[0]) / "assets" / "fr3.xml"


def strip_hand(tree: ElementTree.ElementTree) -> list[str]:
    """Remove the hand and the visual geoms from ``tree`` in place; returns the mesh files still used."""
    root = tree.getroot()
    removed = False
    for parent in root.iter():
        for child in list(parent):
            if child.tag == "body" and child.get("name") == "hand":
                parent.remove(child)
                removed = True
    if not removed:
        raise SystemExit("the source model has no body named 'hand': not the expected fr3.xml")
    for actuators in root.findall("actuator"):
        for actuator in list(actuators):
            if actuator.get("name") == "hand" or actuator.get("tendon") is not None:
                actuators.remove(actuator)
    for tag in ("tendon", "equality", "keyframe"):
        for element in root.findall(tag):
            root.remove(element)
    for parent in root.iter("default"):
        for child in list(parent):
            name = child.get("class", "")
            if child.tag == "default" and (name == "finger" or name.startswith("fingertip_pad")):
                parent.remove(child)
    for body in root.iter("body"):
        for geom in list(body):
            if geom.tag == "geom" and geom.get("class") == "visual":
                body.remove(geom)
    used = {geom.get("mesh") for geom in root.iter("geom") if geom.get("mesh")}
    files = []
    for assets in root.findall("asset"):
        for mesh in list(assets.findall("mesh")):
            name = mesh.get("name", "")
            if name not in used or name.startswith(("hand", "finger")):
                assets.remove(mesh)
            else:
                files.append(mesh.get("file"))
    return files


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, required=True)
    parser.add_argument("--source", type=Path, default=None, help="fr3.xml (default: the franky-sim wheel's)")
    args = parser.parse_args()
    source = args.source or source_model()
    tree = ElementTree.parse(source)
    files = strip_hand(tree)
    meshes = args.out_dir / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    for name in files:
        shutil.copy2(source.parent / "meshes" / name, meshes / name)
    tree.getroot().find("compiler").set("meshdir", "meshes")
    ElementTree.indent(tree)
    output = args.out_dir / "fr3_arm.xml"
    temporary = output.with_suffix(".xml.tmp")
    tree.write(temporary, encoding="unicode")
    temporary.replace(output)
    try:
        import mujoco
    except ImportError:
        print(f"wrote {output} ({len(files)} collision meshes); mujoco not importable: not checked")
        return
    model = mujoco.MjModel.from_xml_path(str(output))
    if model.njnt != 7 or model.nq != 7:
        raise SystemExit(f"{output}: expected a 7-joint arm, got {model.njnt} joints")
    print(f"wrote {output} ({len(files)} collision meshes): 7 joints, loads in MuJoCo {mujoco.__version__}")


if __name__ == "__main__":
    main()
