"""The paper's ablation studies as data (design §5, paper Tables IV-VIII): each
:class:`Study` is a list of :class:`Variant` s, each a set of ``--set`` overrides on top of a
base config; :func:`variant_config` builds one variant's config for one seed."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcstn.config import ExperimentConfig, from_dict, merge_overrides, to_dict
from mcstn.errors import ConfigError
from mcstn.evaluation.tables import paper_numbers as paper


@dataclass(frozen=True)
class Variant:
    """One trained model of a study. ``name`` is its folder; ``row`` / ``column`` place it in
    the paper's table (``column`` None for one-column studies)."""

    name: str
    label: str
    overrides: tuple[str, ...]
    row: str
    column: str | None = None


@dataclass(frozen=True)
class Study:
    name: str
    title: str
    row_header: str
    variants: tuple[Variant, ...]
    description: str = ""

    @property
    def paper(self) -> dict[str, tuple[float, float]]:
        return paper.ABLATIONS.get(self.name, {})

    def variant(self, name: str) -> Variant:
        for v in self.variants:
            if v.name == name:
                return v
        raise ConfigError(f"study {self.name} has no variant {name!r}")


def _stages() -> Study:
    return Study(
        "stages",
        "Number of stages",
        "Stages",
        tuple(
            Variant(f"stages_{n}", f"{n} stage(s)", (f"model.num_stages={n}",), str(n))
            for n in (1, 2, 3, 4)
        ),
        "num_stages 1-4 (paper Table IV; best 2)",
    )


def _alpha() -> Study:
    return Study(
        "alpha",
        "Deep-supervision weight",
        "Weight (α)",
        tuple(
            Variant(
                f"alpha_{a:g}",
                f"α = {a:g}",
                (f"model.loss.deep_supervision_weight={a}",),
                f"{a:g}",
            )
            for a in (0.0, 0.1, 0.2, 0.3)
        ),
        "deep-supervision weight α in {0, 0.1, 0.2, 0.3} (paper Table V; α = 0: none)",
    )


def _correlation() -> Study:
    variants = []
    for n in (2, 3, 4):
        for kind, column in (("single", "Single correlation"), ("multi", "Multi-correlation")):
            variants.append(
                Variant(
                    f"{kind}_s{n}",
                    f"{n} stages / {column}",
                    (
                        f"model.num_stages={n}",
                        f"model.correlation={kind}",
                        # the paper removes deep supervision from both columns (fairness)
                        "model.loss.deep_supervision_weight=0.0",
                    ),
                    str(n),
                    column,
                )
            )
    return Study(
        "correlation",
        "Single vs multi-correlation",
        "Stages",
        tuple(variants),
        "cross-attention in every stage vs after the last only, 2-4 stages, α = 0 (paper Table VI)",
    )


def _fusion() -> Study:
    variants = []
    for n in (2, 3, 4):
        for kind, column in (("one_way", "Template → Search"), ("two_way", "Template ↔ Search")):
            variants.append(
                Variant(
                    f"{kind}_s{n}",
                    f"{n} stages / {column}",
                    (f"model.num_stages={n}", f"model.fusion={kind}"),
                    str(n),
                    column,
                )
            )
    return Study(
        "fusion",
        "One-way vs two-way fusion",
        "Stages",
        tuple(variants),
        "template kept intact vs an extra search -> template cross-attention, 2-4 stages "
        "(paper Table VII)",
    )


def _dense() -> Study:
    rows = (
        ("none", "No dense"),
        ("stages", "Stages only"),
        ("stages_localization", "Stages+Localization"),
    )
    return Study(
        "dense",
        "Dense connection",
        "Settings",
        tuple(Variant(f"dense_{k}", label, (f"model.dense={k}",), label) for k, label in rows),
        "dense connection none / stages only / stages + localization (paper Table VIII)",
    )


STUDIES: dict[str, Study] = {
    s.name: s for s in (_stages(), _alpha(), _correlation(), _fusion(), _dense())
}


def get_study(name: str) -> Study:
    if name not in STUDIES:
        raise ConfigError(f"unknown study {name!r} (known: {', '.join(STUDIES)})")
    return STUDIES[name]


def variant_config(
    base: ExperimentConfig, variant: Variant, seed_index: int, study_dir: str | Path
) -> ExperimentConfig:
    """The config of ``variant`` / seed ``seed_index``: base + the variant's overrides, seeds
    shifted by ``seed_index``, ``train.out_dir = study_dir/<variant>/seed<k>``, the study's
    shared crop cache (unless the base names one)."""
    study_dir = Path(study_dir)
    data = merge_overrides(to_dict(base), list(variant.overrides))
    data["train"]["seed"] = int(base.train.seed) + int(seed_index)
    data["tracker"]["seed"] = int(base.tracker.seed) + int(seed_index)
    data["train"]["out_dir"] = str(study_dir / variant.name / f"seed{seed_index}")
    if data["data"].get("cache_dir") is None:
        data["data"]["cache_dir"] = str(study_dir / "cache")
    try:
        return from_dict(ExperimentConfig, data)
    except ConfigError as exc:
        raise ConfigError(f"variant {variant.name}: {exc}") from None
