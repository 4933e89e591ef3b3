"""atomic_output: the target is the old file or the complete new one, never a part."""

from __future__ import annotations

import pytest

from fs_ecu.model.atomic import atomic_output


def test_clean_exit_replaces_target_with_readable_mode(tmp_path) -> None:
    target = tmp_path / "sub" / "out.txt"
    with atomic_output(target, "w", encoding="utf-8") as fh:
        fh.write("new")
    assert target.read_text() == "new"
    assert target.stat().st_mode & 0o777 == 0o644
    assert [p.name for p in target.parent.iterdir()] == ["out.txt"]


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_an_interrupted_write_keeps_the_old_file_and_leaves_no_temp(tmp_path, exc) -> None:
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(type(exc)):
        with atomic_output(target) as fh:
            fh.write(b"half of the new")
            raise exc
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]


def test_save_figure_writes_a_png_and_closes_the_figure(tmp_path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fs_ecu.plots import save_figure

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    out = save_figure(fig, tmp_path / "sub" / "f.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not plt.fignum_exists(fig.number)
    assert [p.name for p in out.parent.iterdir()] == ["f.png"]
