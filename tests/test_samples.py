"""The sample table: construction, validation with row/column messages, IO round trips."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from gonio.errors import SampleTableError
from gonio.samples import (
    SampleTable,
    capture_geometry,
    in_plane_sweeps,
    read_table,
)


def small_table(n: int = 50) -> SampleTable:
    ti = np.linspace(0, 80, n)
    tr = np.linspace(-80, 80, n)
    rgb = np.stack([np.full(n, 0.1), np.linspace(0.1, 2, n), np.full(n, 0.3)], -1)
    return SampleTable.from_in_plane(
        ti,
        tr,
        rgb,
        theta_l=np.where(np.arange(n) % 2, -40.0, 0.0),
        weight=np.linspace(1, 2, n),
        valid=np.arange(n) != 3,
        extra={"pixel_x": np.arange(n)},
        meta={"source": "test", "channels": "camera_rgb"},
    )


class TestIO:
    @pytest.mark.parametrize("suffix", [".csv", ".parquet", ".npz"])
    def test_round_trip(self, tmp_path: Path, suffix: str) -> None:
        t = small_table()
        path = t.write(tmp_path / f"t{suffix}")
        back = read_table(path)
        np.testing.assert_allclose(back.wi, t.wi, rtol=0, atol=1e-15)
        np.testing.assert_allclose(back.rgb, t.rgb, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(back.theta_l, t.theta_l)
        np.testing.assert_array_equal(back.valid, t.valid)
        np.testing.assert_array_equal(back.weight, t.weight)
        np.testing.assert_array_equal(back.extra["pixel_x"], t.extra["pixel_x"])
        assert back.meta["source"] == "test" and back.channels == "camera_rgb"

    def test_csv_has_the_interchange_columns(self, tmp_path: Path) -> None:
        path = small_table().write(tmp_path / "t.csv")
        header = path.read_text().splitlines()[0].split(",")
        assert header[:12] == [
            "wi_x",
            "wi_y",
            "wi_z",
            "wo_x",
            "wo_y",
            "wo_z",
            "theta_i",
            "theta_r",
            "theta_l",
            "R",
            "G",
            "B",
        ]
        assert (tmp_path / "t.csv.meta.json").is_file()

    @pytest.mark.parametrize(
        ("sidecar", "message"),
        [
            ('{"source": "x", "chan', r"t\.csv\.meta\.json: not valid JSON \(line 1 column 17: "),
            ('{"source": "x\u0001"}', r"t\.csv\.meta\.json: not valid JSON \(line 1 column 14: "),
            ('{"channels": "cmyk"}', r"meta\.json: channels 'cmyk' is not one of camera_rgb"),
            ('{"channels": 3}', r"t\.csv\.meta\.json: channels 3 is not one of"),
            ('{"units": "%"}', r"t\.csv\.meta\.json: units '%' are not fr in 1/sr.*beta / pi"),
            ('{"units": "radiance factor"}', r"meta\.json: units 'radiance factor' are not fr"),
        ],
    )  # fmt: skip
    def test_a_bad_sidecar_is_named(self, tmp_path: Path, sidecar: str, message: str) -> None:
        """A truncated sidecar was "t.csv: cannot read table: ..." (the wrong file), unknown
        channels named no file."""
        path = small_table().write(tmp_path / "t.csv")
        (tmp_path / "t.csv.meta.json").write_text(sidecar)
        with pytest.raises(SampleTableError, match=message):
            read_table(path)

    def test_a_csv_without_sidecar_says_what_it_assumes(
        self, tmp_path: Path, caplog: pytest.LogCaptureFixture
    ) -> None:
        """A CSV without its sidecar was read as fr in 1/sr, model_rgb, without a word."""
        path = small_table().write(tmp_path / "t.csv")
        with caplog.at_level(logging.WARNING, logger="gonio"):
            read_table(path)
        assert not caplog.records  # the sidecar states them: nothing assumed
        (tmp_path / "t.csv.meta.json").unlink()
        with caplog.at_level(logging.WARNING, logger="gonio"):
            table = read_table(path)
        [record] = caplog.records
        assert "t.csv: no metadata sidecar t.csv.meta.json" in record.getMessage()
        assert "1/sr" in record.getMessage() and "model_rgb" in record.getMessage()
        assert table.channels == "model_rgb"

    def test_a_table_in_other_units_is_refused_on_construction(self) -> None:
        with pytest.raises(SampleTableError, match=r"units 'percent' are not fr in 1/sr"):
            SampleTable.from_in_plane([10.0], [5.0], np.ones((1, 3)), meta={"units": "percent"})

    def test_bad_channels_in_parquet_metadata_are_named(self, tmp_path: Path) -> None:
        import pyarrow.parquet as pq

        path = small_table().write(tmp_path / "t.parquet")
        tbl = pq.read_table(path)
        pq.write_table(tbl.replace_schema_metadata({"gonio": '{"channels": "cmyk"}'}), path)
        with pytest.raises(SampleTableError, match=r"t\.parquet metadata: channels 'cmyk'"):
            read_table(path)

    def test_empty_theta_l_cells(self, tmp_path: Path) -> None:
        t = SampleTable.from_in_plane([10.0, 20.0], [5.0, 6.0], np.ones((2, 3)))
        back = read_table(t.write(tmp_path / "t.csv"))
        assert np.isnan(back.theta_l).all()
        assert ",," in (tmp_path / "t.csv").read_text()


class TestValidation:
    def _csv(self, tmp_path: Path, edit: callable) -> Path:
        path = small_table(10).write(tmp_path / "t.csv")
        lines = path.read_text().splitlines()
        header = lines[0].split(",")
        rows = [line.split(",") for line in lines[1:]]
        edit(header, rows)
        path.write_text("\n".join(",".join(r) for r in [header, *rows]) + "\n")
        return path

    def test_nan_names_row_and_column(self, tmp_path: Path) -> None:
        p = self._csv(tmp_path, lambda h, r: r[4].__setitem__(h.index("G"), "nan"))
        with pytest.raises(SampleTableError, match=r"row 5, column G is NaN"):
            read_table(p)

    def test_slightly_negative_fr_is_kept_with_one_warning(self, tmp_path: Path, caplog) -> None:
        """Dark-subtracted noise: -1e-5 is read as it is (it used to fail), counted once."""

        def edit(h: list[str], r: list[list[str]]) -> None:
            r[6][h.index("B")] = "-1e-05"
            r[8][h.index("R")] = "-2e-06"

        with caplog.at_level("WARNING", logger="gonio"):
            t = read_table(self._csv(tmp_path, edit))
        assert t.rgb[6, 2] == -1e-5 and t.rgb[8, 0] == -2e-6
        notes = [r.getMessage() for r in caplog.records if "negative" in r.getMessage()]
        assert len(notes) == 1 and "2 negative fr value(s) (min -1e-05)" in notes[0]

    def test_inf_fr_is_still_an_error(self, tmp_path: Path) -> None:
        p = self._csv(tmp_path, lambda h, r: r[6].__setitem__(h.index("B"), "-inf"))
        with pytest.raises(SampleTableError, match=r"row 7, column B is NaN/inf"):
            read_table(p)

    def test_non_unit_vector(self, tmp_path: Path) -> None:
        p = self._csv(tmp_path, lambda h, r: r[1].__setitem__(h.index("wi_x"), "3.0"))
        with pytest.raises(SampleTableError, match=r"row 2, column wi_x..wi_z is not a unit"):
            read_table(p)

    def test_below_horizon(self) -> None:
        with pytest.raises(SampleTableError, match=r"row 1, column wo_z is below the horizon"):
            SampleTable.from_vectors([[0, 0, 1.0]], [[0, 0.6, -0.8]], [[1, 1, 1]])

    def test_text_cell_and_missing_column(self, tmp_path: Path) -> None:
        p = self._csv(tmp_path, lambda h, r: r[2].__setitem__(h.index("R"), "abc"))
        with pytest.raises(SampleTableError, match=r"row 3, column R: 'abc' is not a number"):
            read_table(p)
        (tmp_path / "m.csv").write_text("wi_x,wi_y\n0,0\n")
        with pytest.raises(SampleTableError, match="missing column") as plain:
            read_table(tmp_path / "m.csv")
        assert "gonio gcms" not in str(plain.value)

    def test_a_table_missing_rgb_columns_is_not_called_spectral(self, tmp_path: Path) -> None:
        """A sample table without G and B (it has angles and R) is a broken table."""
        p = tmp_path / "t.csv"
        p.write_text("wi_x,wi_y,wi_z,wo_x,wo_y,wo_z,R,theta_i,theta_r\n0,0,1,0,0,1,0.1,0,0\n")
        with pytest.raises(SampleTableError, match="missing column") as err:
            read_table(p)
        assert "goniospectrophotometer" not in str(err.value) and "G, B" in str(err.value)

    def test_a_spectral_file_is_pointed_to_gonio_gcms(self) -> None:
        """The shipped GCMS example read as a sample table: the error names the converter."""
        gcms = Path(__file__).parents[1] / "examples" / "gcms_example.csv"
        with pytest.raises(SampleTableError, match=r"missing column.*convert it with `gonio gcms"):
            read_table(gcms)

    def test_empty_and_missing_file(self, tmp_path: Path) -> None:
        (tmp_path / "e.csv").write_text("")
        with pytest.raises(SampleTableError, match="empty"):
            read_table(tmp_path / "e.csv")
        with pytest.raises(SampleTableError, match="no such file"):
            read_table(tmp_path / "nope.csv")

    def test_invalid_rows_may_hold_nan(self) -> None:
        t = SampleTable.from_in_plane(
            [10.0, 20.0], [5.0, 6.0], [[1, 1, 1], [np.nan, 1, 1]], valid=[True, False]
        )
        assert t.mask.tolist() == [True, False]

    def test_failed_write_leaves_no_file(self, tmp_path: Path) -> None:
        t = small_table()
        t.extra["bad"] = np.array([object()] * len(t))  # parquet cannot store it
        with pytest.raises(Exception):  # noqa: B017
            t.write(tmp_path / "t.parquet")
        assert list(tmp_path.iterdir()) == []


class TestSelection:
    def test_subset_theta_l(self) -> None:
        t = small_table()
        assert set(t.subset_theta_l([0]).theta_l) == {0.0}
        assert len(t.subset_theta_l([0, -40])) == len(t)
        with pytest.raises(SampleTableError, match="the table has theta_l -40, 0"):
            t.subset_theta_l([-20])

    def test_a_subset_that_matches_only_part_of_its_list_is_an_error(self) -> None:
        """[0, 40] on a rig table (lamp at 0 and -40) used to keep theta_l = 0 silently."""
        t = small_table()
        with pytest.raises(SampleTableError, match=r"no samples at theta_l 40; the table has"):
            t.subset_theta_l([0, 40])

    def test_sweep_tables_are_subset_by_their_incidences(self) -> None:
        """MERL/GCMS tables: theta_l is the incidence of a sweep (0, 20, 30, 40), so the rig's
        ``0,-40`` names a value they do not have; ``0,40`` selects both sweeps."""
        wi, wo, tl, _ = in_plane_sweeps(retro=False, step=10.0)
        t = SampleTable.from_vectors(wi, wo, np.ones((len(wi), 3)), theta_l=tl)
        with pytest.raises(SampleTableError, match=r"-40; the table has theta_l 0, 20, 30, 40"):
            t.subset_theta_l([0, -40])
        assert set(t.subset_theta_l([0, 40]).theta_l) == {0.0, 40.0}

    def test_concat_and_mask(self) -> None:
        t = small_table()
        both = SampleTable.concat([t, t])
        assert len(both) == 2 * len(t)
        assert both.mask.sum() == 2 * t.mask.sum()


class TestGeometries:
    def test_capture_geometry_is_the_rig_in_the_far_field(self) -> None:
        wi, wo, tl = capture_geometry(points=500)
        t = SampleTable.from_vectors(wi, wo, np.ones((len(wi), 3)), theta_l=tl)
        for theta_l in (-20.0, -30.0, -40.0):
            s = t.subset_theta_l([theta_l])
            # the angle between lamp and camera is |theta_L| at every point
            np.testing.assert_allclose(np.abs(s.theta_i + s.theta_r), abs(theta_l), atol=1e-9)
            np.testing.assert_allclose(s.wi[:, 1], 0, atol=1e-15)
        retro = t.subset_theta_l([0.0])
        cos_angle = np.sum(retro.wi * retro.wo, axis=1)
        np.testing.assert_allclose(cos_angle, np.cos(np.radians(4.6)), atol=1e-12)

    def test_in_plane_sweeps(self) -> None:
        wi, wo, tl, retro = in_plane_sweeps((0.0, 40.0), retro=True, step=1.0)
        t = SampleTable.from_vectors(wi, wo, np.ones((len(wi), 3)), theta_l=tl)
        s = t.subset_theta_l([40.0])
        np.testing.assert_allclose(s.theta_i, 40.0)
        assert s.theta_r.min() == pytest.approx(-89.0) and s.theta_r.max() == pytest.approx(89.0)
        r = t.select(retro == 1)
        np.testing.assert_allclose(r.theta_r, -r.theta_i, atol=1e-9)
        with pytest.raises(SampleTableError):
            in_plane_sweeps((95.0,))


def test_the_documented_csv_example_reads_as_documented(tmp_path: Path) -> None:
    """docs/tables.md's example rows are a valid table: fr in 1/sr at the angles it states."""
    text = (Path(__file__).parents[1] / "docs" / "tables.md").read_text()
    block = text.split("```\n", 2)[1]
    (tmp_path / "doc.csv").write_text(block)
    table = read_table(tmp_path / "doc.csv")
    assert table.channels == "model_rgb"
    np.testing.assert_allclose(table.theta_i, [0.0])
    np.testing.assert_allclose(table.theta_r, [10.0], atol=0.01)
    np.testing.assert_allclose(table.rgb, [[0.241, 0.198, 0.133]])
