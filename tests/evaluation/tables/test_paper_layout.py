"""The paper's KITTI and nuScenes tables (``mcstn report``) from fixed evaluation folders,
next to the paper's numbers."""

from __future__ import annotations

from mcstn.cli.main import main


def test_report_reproduces_the_kitti_table(tmp_path, capsys, tracklet, write_result):
    car = write_result(
        tmp_path / "car", "kitti", [tracklet("19-1", "Car", 2, 1), tracklet("19-2", "Car", 1, 1)]
    )
    ped = write_result(tmp_path / "ped", "kitti", [tracklet("19-3", "Pedestrian", 0, 2)])
    md, tex = tmp_path / "out" / "report.md", tmp_path / "report.tex"
    assert main(["report", str(car), str(ped), "--out", str(md), "--latex", str(tex)]) == 0
    dash = "–"
    expected = "\n".join(
        [
            "**KITTI — Success / Precision (paper: MCSTN (paper))**",
            "",
            "| Method | Car Frames | Car Success | Car Precision | Pedestrian Frames "
            "| Pedestrian Success | Pedestrian Precision | Van Frames | Van Success "
            "| Van Precision | Cyclist Frames | Cyclist Success | Cyclist Precision "
            "| Mean Frames | Mean Success | Mean Precision |",
            "|:---|" + "---:|" * 15,
            "| MCSTN (paper) | 6424 | 73.6 | 84.7 | 6088 | 56.8 | 83.7 | 1248 | 62.6 | 74.4 "
            "| 308 | 41.4 | 54.6 | 14068 | 64.6 | 82.7 |",
            f"| Ours | 5 | 61.0 | 60.0 | 2 | 2.5 | 0.0 | {dash} | {dash} | {dash} | {dash} "
            f"| {dash} | {dash} | 7 | 44.3 | 42.9 |",
            f"| Ours − paper | -6419 | -12.6 | -24.7 | -6086 | -54.3 | -83.7 | {dash} | {dash} "
            f"| {dash} | {dash} | {dash} | {dash} | -14061 | -20.3 | -39.8 |",
            "",
            "- IoU: exact; split: test",
            f"- Ours: {car} (Car); {ped} (Pedestrian)",
            "- Ours: Mean pools Car, Pedestrian only (the paper's Mean pools Car, Pedestrian, "
            "Van, Cyclist)",
            "",
        ]
    )
    assert md.read_text() == expected
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == "KITTI — Success / Precision (paper: MCSTN (paper))"
    assert lines[3].startswith("-" * 14 + "+-")
    assert [c.strip() for c in lines[6].split("|")][:4] == ["Ours", "5", "61.0", "60.0"]
    assert f"wrote {md}" in out and f"wrote {tex}" in out
    latex = tex.read_text()
    assert "\\begin{tabular}{l|ccc|ccc|ccc|ccc|ccc}" in latex
    assert "Method & \\multicolumn{3}{c|}{Car} &" in latex
    assert "\\multicolumn{3}{c}{Mean} \\\\" in latex
    assert "Ours $-$ paper & -6419 & -12.6 & -24.7 & -6086 & -54.3 & -83.7 & --" in latex
    assert "\\label{table:kitti}" in latex


def test_nuscenes_table_prints_the_class_mapping(tmp_path, tracklet, write_result):
    car = write_result(
        tmp_path / "car",
        "nuscenes",
        [tracklet("s-1", "car", 3, 0)],
        notes=["class mapping: car -> KITTI-trained Car model"],
        split="val",
    )
    truck = write_result(
        tmp_path / "truck", "nuscenes", [tracklet("s-2", "truck", 2, 1)], split="val"
    )
    a = write_result(tmp_path / "a", "kitti", [tracklet("19-1", "Car", 1, 0)])
    b = write_result(tmp_path / "b", "kitti", [tracklet("19-1", "Car", 0, 1)])
    md = tmp_path / "r.md"
    assert main(["report", str(car), str(truck), f"A={a}", f"B={b}", "--out", str(md)]) == 0
    text = md.read_text()
    kitti, nus = text.split("\n\n**")
    assert "| A | 1 | 100.0 | 100.0 |" in kitti and "| B | 1 | 2.5 | 0.0 |" in kitti
    assert "| A − paper | -6423 | +26.4 | +15.3 |" in kitti
    assert nus.startswith("nuScenes — Success / Precision")
    assert "| Ours | 3 | 100.0 | 100.0 | – | – | – | 3 | 67.5 | 66.7 |" in nus
    assert "- IoU: exact; split: val" in nus
    # the eval note, and the config's mapping for the class without a note
    assert "- class mapping: car -> KITTI-trained Car model" in nus
    assert "- class mapping: truck -> KITTI-trained Van model" in nus
    # one class in two folders of the same label is ambiguous
    assert main(["report", str(a), str(b)]) == 1
