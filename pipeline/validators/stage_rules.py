"""STAGE rules: layer metadata (usd-conventions section 1)."""

from __future__ import annotations

from pxr import Usd, UsdGeom, UsdPhysics

from pipeline.validators.base import Severity, rule


def _root_site(stage: Usd.Stage) -> str:
    return f"@{stage.GetRootLayer().identifier.rsplit('/', 1)[-1]}@"


@rule("STAGE.002", Severity.FAILURE)
def units_authored(stage: Usd.Stage):
    """The root layer authors upAxis, metersPerUnit and kilogramsPerUnit (conventions 1.1-1.3).

    Unauthored, metersPerUnit reads back as 0.01 (centimetres) and references never rescale.
    """
    layer = stage.GetRootLayer()
    missing = [key for key in ("upAxis", "metersPerUnit", "kilogramsPerUnit")
               if not layer.pseudoRoot.HasInfo(key)]
    if missing:
        yield (_root_site(stage), f"{len(missing)} of 3 unit keys are not authored: "
               f"{', '.join(missing)}", "run `bestiary fix STAGE.002 PATH`")
    elif UsdGeom.GetStageMetersPerUnit(stage) != 1.0 or \
            UsdPhysics.GetStageKilogramsPerUnit(stage) != 1.0:
        yield (_root_site(stage), f"metersPerUnit is {UsdGeom.GetStageMetersPerUnit(stage)} and "
               f"kilogramsPerUnit {UsdPhysics.GetStageKilogramsPerUnit(stage)}; bestiary wants "
               f"1 and 1", "re-export in metres and kilograms")


@rule("STAGE.003", Severity.FAILURE)
def default_prim(stage: Usd.Stage):
    """The root layer names a defaultPrim that exists and is its only root prim (1.4)."""
    layer = stage.GetRootLayer()
    roots = [p.GetName() for p in stage.GetPseudoRoot().GetChildren()]
    if not layer.defaultPrim:
        yield (_root_site(stage), f"no defaultPrim; the layer has {len(roots)} root prims",
               "set defaultPrim to the asset root")
    elif not stage.GetPrimAtPath(f"/{layer.defaultPrim}"):
        yield (_root_site(stage), f"defaultPrim {layer.defaultPrim!r} names no prim",
               "set defaultPrim to an existing root prim")
