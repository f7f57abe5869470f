"""genome stage: expand the checked genome document (skeleton, body plan or assembly, whose
parts were joined when it was loaded) into a JointTree."""

from dataclasses import dataclass

from bestiary.genome.bodyplan import expand_bodyplan
from bestiary.genome.tree import mirror_rows, tree_from_rows
from bestiary.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class GenomeConfig:
    section_length: float = 0.1  # metres per body-plan section, before the genome's scale


@register_stage(name="genome", config=GenomeConfig, requires=("genome_doc",),
                provides=("genome",))
def genome(ctx, cfg: GenomeConfig) -> None:
    """Turn the genome document into a parent-first JointTree with mirrors expanded."""
    doc = ctx.artifacts["genome_doc"]
    if doc.format == "bodyplan":
        rows = expand_bodyplan(doc.doc, section_length=cfg.section_length)
    else:
        rows = doc.doc["joints"]
    tree = tree_from_rows(mirror_rows(rows))
    ctx.artifacts["genome"] = tree
    ctx.summary = f"{doc.format}, {len(tree)} joints"
