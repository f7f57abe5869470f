"""STAGE.010 on time samples: every sample of a layer is read up to ALL_SAMPLES, and beyond
that 25 of each attribute's, the first and the last among them."""

import math

from pxr import Gf, Sdf

from bestiary.validators import stage_rules


def layer_with_samples(count: int, bad_at: int) -> Sdf.Layer:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    prim = Sdf.CreatePrimInLayer(layer, "/Walker")
    prim.specifier, prim.typeName = Sdf.SpecifierDef, "Xform"
    attr = Sdf.AttributeSpec(prim, "xformOp:translate", Sdf.ValueTypeNames.Double3)
    for frame in range(count):
        value = Gf.Vec3d(frame, 0, math.nan if frame == bad_at else 0)
        layer.SetTimeSample(attr.path, frame, value)
    return layer


def test_every_sample_is_read_in_a_layer_under_the_limit():
    found = stage_rules._nonfinite_attributes(layer_with_samples(240, bad_at=117))
    assert found == [("/Walker.xformOp:translate", 1)]


def test_a_layer_over_the_limit_reads_a_spread_of_samples(monkeypatch):
    monkeypatch.setattr(stage_rules, "ALL_SAMPLES", 100)
    assert stage_rules._nonfinite_attributes(layer_with_samples(240, bad_at=239)) == \
        [("/Walker.xformOp:translate", 1)]                      # the last is always read
    assert stage_rules._nonfinite_attributes(layer_with_samples(240, bad_at=117)) == []


def test_a_non_finite_quaternion_sample_is_found_in_every_precision():
    """Orientation samples (a world's 52,000) are read through USD's own quaternion arrays:
    a NaN in any part of any of them, in half, float or double, is found."""
    for type_name, quat in ((Sdf.ValueTypeNames.Quath, Gf.Quath),
                            (Sdf.ValueTypeNames.Quatf, Gf.Quatf),
                            (Sdf.ValueTypeNames.Quatd, Gf.Quatd)):
        for part in range(4):
            layer = Sdf.Layer.CreateAnonymous(".usda")
            prim = Sdf.CreatePrimInLayer(layer, "/Walker")
            prim.specifier, prim.typeName = Sdf.SpecifierDef, "Xform"
            attr = Sdf.AttributeSpec(prim, "xformOp:orient", type_name)
            for frame in range(40):
                parts = [1.0, 0.0, 0.0, 0.0]
                if frame in (7, 30):
                    parts[part] = math.inf if frame == 30 else math.nan
                layer.SetTimeSample(attr.path, frame, quat(*parts))
            assert stage_rules._nonfinite_attributes(layer) == \
                [("/Walker.xformOp:orient", 2)], (type_name, part)
            clean = Sdf.Layer.CreateAnonymous(".usda")
            prim = Sdf.CreatePrimInLayer(clean, "/Walker")
            attr = Sdf.AttributeSpec(prim, "xformOp:orient", type_name)
            clean.SetTimeSample(attr.path, 0, quat(1.0, 0.0, 0.0, 0.0))
            assert stage_rules._nonfinite_attributes(clean) == []
