"""Workflows: a scene declares what a run needs, and the run asks each stage for that.

- `modalsuper.workflows.scene`: `Scene` (TOML or dataclass), the built-in scenes.
- `modalsuper.workflows.run`: `run_scene`, `RunResult`, `write_results`.
- `modalsuper.workflows.demo`: the paper's experiment end to end.
"""

from .demo import DemoConfig, run_demo
from .demo_output import run_and_write_demo, write_demo
from .run import RunResult, run_scene, write_results
from .scene import Scene, SceneError, builtin_scenes, resolve_scene

__all__ = ["Scene", "SceneError", "builtin_scenes", "resolve_scene", "run_scene", "RunResult",
           "write_results", "DemoConfig", "run_demo", "write_demo",
           "run_and_write_demo"]
