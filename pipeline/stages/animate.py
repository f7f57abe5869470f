"""animate stage: a run and a walk fitted to the creature's legs, an idle and a graze.

The gait follows the leg count (bipeds alternate; quadrupeds walk, trot or gallop by Froude
number; hexapods use the tripod; more legs a metachronal wave; no legs undulate; any of them
paces where its legs would touch at less than half the stride), stride and frequency follow
the hip height (the stride no longer than keeps neighbouring legs apart), and feet are
planted by analytic two-bone IK (pipeline/geometry/motion/: the run in run.py, the idle in idle.py,
rotation kernels in geometry/rotations.py). The clips cover the same
frames, each a whole number of its cycles, so they loop exactly; the run's and the walk's
root motion per cycle is recorded for the world.
"""

from __future__ import annotations

from dataclasses import dataclass

from bestiary.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class AnimateConfig:
    fps: float = 24.0              # frames per second
    cycle_frames: int = 0          # frames per run cycle; 0 = from the stride frequency
    gait: str = "auto"             # auto | walk | trot | pace | gallop (quadrupeds only)
    froude: float = 1.0            # Froude number v^2 / (g h) of the run
    gallop_froude: float = 3.0     # a quadruped's run (gait auto): a gallop
    walk: bool = True              # also bake the walk
    walk_froude: float = 0.25      # Froude number of the walk
    step_height: float = 0.1       # foot lift in swing at a walk, of the leg's length
    min_frames: int = 72           # clips repeat whole cycles to at least this many frames
    idle: bool = True              # also bake the idle (breathing, looking around)
    graze: bool = True             # also bake the graze (head down at the ground, cropping)


@register_stage(name="animate", config=AnimateConfig, requires=("skeleton",),
                provides=("animations",))
def animate(ctx, cfg: AnimateConfig) -> None:
    """Bake the run, the walk, the idle and the graze as joint-local transforms on every
    frame."""
    from bestiary.geometry.motion import GaitParams, bake_clips

    skeleton = ctx.artifacts["skeleton"]
    params = GaitParams(fps=cfg.fps, cycle_frames=cfg.cycle_frames, gait=cfg.gait,
                        froude=cfg.froude, gallop_froude=cfg.gallop_froude,
                        step_height=cfg.step_height,
                        min_frames=cfg.min_frames)
    clips = bake_clips(skeleton, params, cfg.walk_froude if cfg.walk else None, cfg.idle,
                       cfg.graze)
    run = clips[0]
    walk = next((c for c in clips if c.name == "walk"), None)
    ctx.artifacts["animations"] = clips
    ctx.summary = (f"{run.gait} run: {run.cycle_frames} frames per cycle at {cfg.fps:g} fps, "
                   f"stride {run.root_motion[2]:.3f} m, {run.speed:.2f} m/s; "
                   + (f"{walk.gait} walk {walk.speed:.2f} m/s; " if walk else "")
                   + f"{run.n_frames} frames"
                   + "".join(f" with {c.name}" for c in clips if c.name in ("idle", "graze")))
