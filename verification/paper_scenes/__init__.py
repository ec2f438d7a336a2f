"""The paper's numerical examples as scenes: TOML scene files shipped with the package
(``files/``), validated against their kind's specification before any computation
(:mod:`.schema`), run with checkpoints and written whole (:mod:`.runner`).

    from verification.paper_scenes import list_scenes, load_scene, run_scene
    scene = load_scene("constriction-upper", quick=True)
    summary = run_scene(scene, "out/constriction-upper")
"""

from __future__ import annotations

from pathlib import Path

from verification.paper_scenes import bolus as _bolus  # noqa: F401 (registers)
from verification.paper_scenes import constriction as _constriction  # noqa: F401 (registers)
from verification.paper_scenes import swelling as _swelling  # noqa: F401 (registers)
from verification.paper_scenes import resnorms as _resnorms  # noqa: F401
from verification.paper_scenes.runner import (SceneDirectoryError, SceneRunError, load_summary,
                                              run_scene)
from verification.paper_scenes.schema import Scene, SceneFileError, parse_override, resolve

FILES = Path(__file__).resolve().parent / "files"


def scene_files() -> dict[str, Path]:
    """name -> shipped scene file."""
    return {p.stem: p for p in sorted(FILES.glob("*.toml"))}


def list_scenes() -> list[dict]:
    """Every shipped scene: name, description, run time, file."""
    out = []
    for name, path in scene_files().items():
        s = resolve(path)
        out.append({"name": name, "description": s.meta["description"],
                    "run_time": s.meta.get("run_time", "?"), "file": str(path)})
    return out


def load_scene(name_or_path: str, *, quick: bool = False, overrides: dict | None = None
               ) -> Scene:
    """A shipped scene by name, or a scene file by path (``.toml``)."""
    files = scene_files()
    if name_or_path in files:
        return resolve(files[name_or_path], quick=quick, overrides=overrides)
    if name_or_path.endswith(".toml"):
        return resolve(name_or_path, quick=quick, overrides=overrides)
    raise SceneFileError(f"unknown scene {name_or_path!r}; shipped scenes: "
                         f"{', '.join(files)} (or give a path to a .toml file)")


__all__ = ["list_scenes", "load_scene", "run_scene", "scene_files", "Scene",
           "SceneFileError", "SceneRunError", "SceneDirectoryError", "parse_override", "load_summary"]
