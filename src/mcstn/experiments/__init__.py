"""The paper's experiments: ablation studies (:mod:`.ablation`) and the one-command
reproduction of the KITTI table (:mod:`.reproduce`); their tables and the paper's own numbers
are in :mod:`mcstn.evaluation.tables`."""
