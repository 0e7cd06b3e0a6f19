"""Result tables, all drawn by the one :class:`~mcstn.evaluation.tables.render.Table` type
(aligned text, Markdown, LaTeX).

* :mod:`.render`: the Table type, its styles and the value formatting;
* :mod:`.comparison`: one result per category, and several methods side by side;
* :mod:`.waymo`: the Waymo LiDAR-SOT tables (per difficulty);
* :mod:`.eval_dirs`: ``mcstn eval`` output folders read back;
* :mod:`.paper_layout`: the paper's KITTI / nuScenes / Waymo tables from those folders;
* :mod:`.ablation`: an ablation study's tables and plot;
* :mod:`.reproduce`: the KITTI table of ``mcstn reproduce``;
* :mod:`.paper_numbers`: the paper's own numbers.
"""
