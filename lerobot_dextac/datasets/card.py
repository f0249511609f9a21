"""Dataset card (README.md in the dataset root) of a DexTac dataset: what each feature is, its units
and frame. Built with LeRobot's ``create_lerobot_dataset_card`` so it has the Hub's metadata header;
``dataset.push_to_hub(dataset_description=card_description(meta))`` puts the same text on the Hub.
"""

from __future__ import annotations

import json
from pathlib import Path

from lerobot_dextac.features import FINGER_JOINTS, FINGERS, FIXED_CAMERA, STEREO_SIDES, tactile_camera

_STATE_DOC = {
    "pos": ("rad", "joint angle, GX11 order: thumb joint1-3, index joint4-7, middle joint8-11"),
    "force_n": (
        "N",
        "fingertip normal force f_z (DexTac eq. 3: summed z-displacement of pressed markers x force gain), "
        ">= 0 when pressed",
    ),
    "cop_x_mm": ("mm", "centre of pressure x (eq. 4), fingertip sensor frame"),
    "cop_y_mm": ("mm", "centre of pressure y (eq. 4), fingertip sensor frame"),
}

FRAMES_DOC = (
    "**Fingertip sensor frame** (marker clouds, CoP): millimetres, origin at the centre of the BioTip dome's "
    "sphere (radius 10 mm), +z the outward normal through the apex, x/y the tangent plane at the apex "
    "(x = fingertip link x axis, the nail side when the finger flexes). Marker i is the same physical "
    "marker in every frame, episode and dataset (Fibonacci order from the apex)."
)


def _name_doc(name: str) -> tuple[str, str]:
    head, suffix = name.split(".", 1)
    if suffix == "pos":
        finger = next((f for f, js in FINGER_JOINTS.items() if head in js), "?")
        return "rad", f"{head}: {finger} finger joint angle"
    unit, what = _STATE_DOC[suffix]
    return unit, f"{name.split('.', 1)[0]}: {what}"


def card_description(info: dict, episodes: list[dict] | None = None, notes: str = "") -> str:
    """Markdown body: overview, feature table with units, frames, per-episode outcomes."""
    feats = info["features"]
    fps = info["fps"]
    lines = [
        "DexTac hand-by-hand teaching demonstrations: a GX11 three-finger hand with BioTip (GelStereo) "
        "tactile fingertips grasps a syringe and pushes its plunger. Recorded with the `lerobot_dextac` "
        f"plugin (robot `gex_dextac`, teleoperator `gex_kinesthetic`) at {fps} Hz.",
        "",
        f"- episodes: {info.get('total_episodes')}, frames: {info.get('total_frames')}, "
        f"fps: {fps} (timestamp = frame_index / {fps} s)",
        f"- robot_type: `{info.get('robot_type')}`",
        "",
        "### Features",
        "",
        "| feature | dtype | shape | unit | meaning |",
        "|---|---|---|---|---|",
    ]
    for key, ft in feats.items():
        shape = "x".join(str(s) for s in ft["shape"])
        if key in ("observation.state", "action"):
            what = (
                "measured state at the frame's start"
                if key == "observation.state"
                else "DexTac action a_t taught in this frame = {joint positions after the step (rad), measured F (N), "
                "measured C (mm)}; on deployment the targets {q_d, F_d, C_d}"
            )
            lines.append(f"| `{key}` | {ft['dtype']} | {shape} | see below | {what} |")
        elif key.startswith("observation.images."):
            cam = key.rsplit(".", 1)[1]
            if cam == FIXED_CAMERA:
                what = "fixed RGB camera beside the hand"
            else:
                finger, _, side = cam.split("_")
                what = f"BioTip stereo camera image, {finger} fingertip, {side} camera (markers on the gel)"
            lines.append(f"| `{key}` | {ft['dtype']} | {shape} | uint8 RGB | {what} |")
        elif key.startswith("observation.tactile.") and key.endswith("_valid"):
            finger = key.rsplit(".", 1)[1].split("_")[0]
            lines.append(
                f"| `{key}` | {ft['dtype']} | {shape} | - | {finger} fingertip marker validity: 1 tracked, "
                "0 lost (its displacement is then stored as 0) |"
            )
        elif key.startswith("observation.tactile."):
            finger = key.rsplit(".", 1)[1].split("_")[0]
            lines.append(
                f"| `{key}` | {ft['dtype']} | {shape} | 10 um | {finger} fingertip marker displacement "
                "P_i(t) - P_i(0), 415 markers x (x, y, z), sensor frame; P_i(0) in meta/dextac_biotip.json; "
                "0 for a lost marker, see its mask |"
            )
        elif key in ("timestamp",):
            lines.append(f"| `{key}` | {ft['dtype']} | {shape} | s | time since episode start |")
        else:
            lines.append(f"| `{key}` | {ft['dtype']} | {shape} | - | LeRobot index |")
    names = feats.get("observation.state", {}).get("names") or []
    if names:
        lines += [
            "",
            "Components of `observation.state` and `action` (same names, same order):",
            "",
            "| # | name | unit | meaning |",
            "|---|---|---|---|",
        ]
        for i, n in enumerate(names):
            unit, what = _name_doc(n)
            lines.append(f"| {i} | `{n}` | {unit} | {what} |")
    lines += [
        "",
        "### Frames",
        "",
        FRAMES_DOC,
        "",
        "Force and CoP in `observation.state` are computed from the marker cloud of the same frame with "
        "eqs. (1)-(4) (`lerobot_dextac.tactile.biotip.read_markers`); the marker clouds let you recompute "
        "them with other thresholds or gains.",
        "",
        "Tactile images: "
        + ", ".join(f"`{tactile_camera(f, s)}`" for f in FINGERS for s in STEREO_SIDES)
        + " (one stereo pair per fingertip).",
    ]
    if episodes:
        lines += [
            "",
            "### Episodes",
            "",
            "| episode | syringe (mL) | seed | frames | outcome | reason |",
            "|---|---|---|---|---|---|",
        ]
        for e in episodes:
            lines.append(
                f"| {e.get('episode_index')} | {e.get('syringe_ml')} | {e.get('seed')} | {e.get('frames')} | "
                f"{e.get('outcome')} | {e.get('reason')} |"
            )
    if notes:
        lines += ["", notes]
    return "\n".join(lines)


CARD_TAGS = ["dextac", "tactile", "dexterous-hand", "kinesthetic-teaching"]


def write_card(
    root: str | Path,
    repo_id: str | None = None,
    episodes: list[dict] | None = None,
    notes: str = "",
    license: str = "apache-2.0",
) -> Path:
    """Write README.md (dataset card) into the dataset root from its meta/info.json."""
    from lerobot.datasets.utils import create_lerobot_dataset_card

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    card = create_lerobot_dataset_card(
        tags=CARD_TAGS,
        license=license,
        repo_id=repo_id,
        dataset_description=card_description(info, episodes, notes),
        dataset_structure=f"[meta/info.json](meta/info.json):\n```json\n{json.dumps(info, indent=2)}\n```\n",
    )
    path = root / "README.md"
    path.write_text(str(card))
    return path


def push_dataset(
    root: str | Path,
    repo_id: str,
    tags: list[str] | None = None,
    private: bool | None = None,
    episodes: list[dict] | None = None,
) -> None:
    """Upload the dataset at ``root`` as ``repo_id`` with LeRobot's ``push_to_hub``, the card carrying our
    feature table and per-episode outcomes (what lerobot-record's ``--dataset.push_to_hub`` does)."""
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset(repo_id, root=root)
    info = json.loads((Path(root) / "meta" / "info.json").read_text())
    ds.push_to_hub(
        tags=[*CARD_TAGS, *(tags or [])], private=private, dataset_description=card_description(info, episodes)
    )
