"""A study writes only inside its folders: plain names in specs, a report folder it owns."""

from __future__ import annotations

from pathlib import Path

import pytest

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.render import write_report
from cornerpoint3d.study.spec import load_study

from test_study import _spec, tiny_config  # noqa: F401  (fixture)

BAD_NAMES = ["../../../X", "/abs/run", "a/b", "..", "a..b", ".hidden", "", "a\\b"]


def _quoted(name: str) -> str:
    return "'" + name.replace("'", "''") + "'"


@pytest.mark.parametrize("name", BAD_NAMES)
def test_a_run_name_that_is_a_path_is_refused(tmp_path, tiny_config, name):
    path = _spec(tmp_path, tiny_config, f"  {_quoted(name)}: {{config: {tiny_config}, source: src}}")
    with pytest.raises(InputError, match=r"is not a plain name") as err:
        load_study(path)
    assert str(err.value).startswith(f"{path}: runs.{name}: ")


@pytest.mark.parametrize("name", ["../../../T", "/abs/victim", "", ".t", "t/u"])
@pytest.mark.parametrize("kind", ["tables", "sweeps", "heatmaps", "gcs_panels"])
def test_a_table_or_figure_name_that_is_a_path_is_refused(tmp_path, tiny_config, name, kind):
    entry = {
        "tables": f"  - {{name: {_quoted(name)}, title: u, target: tgt, rows: [base]}}",
        "sweeps": f"sweeps:\n  - {{name: {_quoted(name)}, title: s, parameter: p, runs: [base], "
                  "targets: {src: 1, tgt: 2}}",
        "heatmaps": f"heatmaps:\n  - {{name: {_quoted(name)}, title: h, target: tgt, runs: [base]}}",
        "gcs_panels": f"gcs_panels:\n  - {{name: {_quoted(name)}, title: g, panels: [[t, ros]]}}",
    }[kind]
    path = _spec(tmp_path, tiny_config, "", entry)
    with pytest.raises(InputError, match=r"\[\d\]\.name: .*is not a plain name") as err:
        load_study(path)
    assert str(err.value).startswith(f"{path}: {kind}[")


def test_a_domain_name_that_is_a_path_is_refused(tmp_path, tiny_config):
    path = _spec(tmp_path, tiny_config)
    path.write_text(path.read_text().replace("  tgt: {root:", "  ../tgt: {root:", 1))
    with pytest.raises(InputError, match=r"domains\.\.\./tgt: '\.\./tgt' is not a plain name"):
        load_study(path)


def test_report_refuses_a_folder_with_files_it_did_not_write(tmp_path, tiny_config):
    spec = load_study(_spec(tmp_path, tiny_config))
    victim_dir = tmp_path / "mine"
    victim_dir.mkdir()
    (victim_dir / "report.md").write_text("my notes\n")
    with pytest.raises(InputError, match="did not write"):
        write_report(spec, tmp_path / "study", victim_dir, shipped=None)
    assert (victim_dir / "report.md").read_text() == "my notes\n"
    assert sorted(p.name for p in victim_dir.iterdir()) == ["report.md"]


def test_report_refuses_a_file_added_to_its_own_folder(tmp_path, tiny_config):
    from cornerpoint3d.study.report_folder import check_report_folder, record_report_files

    folder = tmp_path / "report"
    (folder / "figures").mkdir(parents=True)
    (folder / "report.md").write_text("x\n")
    record_report_files(folder)
    check_report_folder(folder)  # its own files: fine
    (folder / "figures" / "holiday.png").write_bytes(b"\x89PNG")
    with pytest.raises(InputError, match=r"1 file\(s\) that `study report` did not write \(figures/holiday.png\)"):
        check_report_folder(folder)


@pytest.mark.parametrize("tables, message", [
    ("  - {name: u, title: u, target: tgt, rows: [base], alpha: .inf}", r"tables\[1\]\.alpha: must be a finite number"),
    ("  - {name: u, title: u, target: tgt, rows: [base], paper: {base: [.nan, 1, 2, 3]}}",
     r"tables\[1\]\.paper\.base: must map metrics to finite numbers"),
])
def test_nan_or_inf_in_a_spec_is_refused_naming_the_key(tmp_path, tiny_config, tables, message):
    with pytest.raises(InputError, match=message):
        load_study(_spec(tmp_path, tiny_config, "", tables))


def test_a_report_folder_written_before_the_record_is_still_accepted(tmp_path):
    from cornerpoint3d.study.report_folder import check_report_folder

    folder = tmp_path / "report"
    (folder / "figures").mkdir(parents=True)
    for name in ("report.json", "report.md", "index.html", "t.csv", "figures/t__precision_recall.png"):
        (folder / name).write_text("x\n")
    check_report_folder(folder)
    (folder / "notes.txt").write_text("mine\n")
    with pytest.raises(InputError, match=r"notes\.txt"):
        check_report_folder(folder)
