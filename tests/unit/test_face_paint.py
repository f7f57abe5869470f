"""The face's own colours (coats.face_paint): a dark, wet nose on a mammal's face and a
horn-coloured bill on a bird's. A blind review (seed 3141) read every face as fur to the
lips: "no nose", "the beak of the same fur as the face"."""

import numpy as np

from bestiary.genome.formats import check_genome
from bestiary.genome.prior import load_prior, random_plan
from bestiary.geometry.surface.coats import FACE_PAINT, face_paint, nose_tips
from bestiary.runner import run_artifacts


def _skeleton(kind):
    doc = random_plan(np.random.default_rng(8), kind, load_prior(), archetype=kind)
    return doc, run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]


def test_a_mammals_nose_is_painted_at_the_front_of_its_snout_and_nowhere_else():
    doc, skel = _skeleton("dog")
    assert doc["skull"] in FACE_PAINT
    [(head, forward, tip, r_tip, r_head)] = nose_tips(skel)
    assert (tip - head) @ forward > 1.5 * r_head           # the nose, ahead of the cranium
    front = tip + r_tip * forward                           # on the skin at the nose's end
    behind = head - r_head * forward                        # the back of the skull
    above_eye = head + 0.9 * r_head * np.array([0.0, 1.0, 0.0])
    paint = face_paint(np.stack([front, behind, above_eye, skel.positions[0]]),
                       nose_tips(skel), "mammal")
    assert paint[0] == 1.0 and (paint[1:] == 0.0).all()


def test_a_birds_bill_is_painted_ahead_of_its_cranium():
    doc, skel = _skeleton("bird")
    assert doc["skull"] == "beak"
    [(head, forward, tip, r_tip, r_head)] = nose_tips(skel)
    points = np.stack([0.5 * (head + 1.2 * r_head * forward) + 0.5 * tip,   # mid-bill
                       tip + r_tip * forward,                                  # its point
                       head - 0.9 * r_head * forward,                          # the nape
                       head + 0.95 * r_head * np.array([0.0, 1.0, 0.0])])      # the crown
    paint = face_paint(points, nose_tips(skel), "beak")
    assert (paint[:2] == 1.0).all() and (paint[2:] == 0.0).all()
