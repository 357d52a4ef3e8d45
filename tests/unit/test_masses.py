"""Masses a user gives (`bigrasp predict --mass`, a `<mesh stem>.mass.txt` sidecar), their
precedence over the YCB and category tables and the density estimate, and the plausibility
warning on a density-estimated mass."""
from pathlib import Path

import pytest

from bigrasp.flows import cli
from bigrasp.errors import InputError
from bigrasp.grasp.masses import (PLAUSIBLE_BOX_DENSITY, mass_plausibility, object_mass, parse_mass,
                                  sidecar_mass, sidecar_path)

YCB_TABLE = "| mug/ycb_025_mug.obj | mug | 0.118 |\n"


@pytest.fixture
def sources(tmp_path):
    md = tmp_path / "SOURCES.md"
    md.write_text("| file | object | real mass (kg, YCB sheet) |\n|---|---|---|\n" + YCB_TABLE)
    return md


# --- precedence: --mass > sidecar > YCB table > category table > density -----------------------

def test_a_given_mass_comes_first_then_ycb_then_category_then_density(sources):
    ycb_mug = "/anywhere/ycb_025_mug.obj"
    assert object_mass(ycb_mug, "mug", ycb_sources=sources, given=0.5) == (0.5, "user")
    assert object_mass(ycb_mug, "mug", ycb_sources=sources, given=0.4, given_source="sidecar") == (0.4, "sidecar")
    assert object_mass(ycb_mug, "mug", ycb_sources=sources) == (0.118, "ycb")
    assert object_mass("/anywhere/mug_0001.obj", "mug", ycb_sources=sources) == (0.35, "category")
    assert object_mass("/anywhere/thing.obj", "unknown", ycb_sources=sources) == (None, "density")
    assert object_mass("/anywhere/thing.obj", "unknown", ycb_sources=sources, given=None) == (None, "density")


def test_the_flag_beats_the_sidecar_which_beats_the_tables(tmp_path):
    from bigrasp.grasp.predict_grasp import given_mass

    mesh = tmp_path / "pan.obj"
    assert given_mass(mesh, None, True) == (None, "user")          # nothing given: the tables decide
    (tmp_path / "pan.mass.txt").write_text("1.2\n")
    assert given_mass(mesh, None, True) == (1.2, "sidecar")
    assert given_mass(mesh, 0.8, True) == (0.8, "user")            # --mass over the sidecar
    assert given_mass(mesh, None, False) == (None, "user")         # no lift test: the sidecar is not read
    (tmp_path / "pan.mass.txt").write_text("abc\n")
    assert given_mass(mesh, 0.8, True) == (0.8, "user")            # --mass given: a bad sidecar is not read


# --- the sidecar --------------------------------------------------------------------------------

def test_a_sidecar_beside_the_mesh_is_parsed_with_comments(tmp_path):
    mesh = tmp_path / "pan.obj"
    assert sidecar_path(mesh) == tmp_path / "pan.mass.txt"          # as pan.labels.txt
    assert sidecar_mass(mesh) is None
    (tmp_path / "pan.mass.txt").write_text("# scanned frying pan, kitchen scale\n  1.05   # kg\n\n")
    assert sidecar_mass(mesh) == pytest.approx(1.05)


@pytest.mark.parametrize("text, shown", [("abc", "'abc'"), ("0", "'0'"), ("-1.5", "'-1.5'"), ("nan", "'nan'"),
                                         ("inf", "'inf'"), ("1 2", "'1 2'"), ("# only a comment\n", "''")])
def test_a_malformed_sidecar_is_an_input_error_naming_the_file(tmp_path, text, shown):
    (tmp_path / "pan.mass.txt").write_text(text)
    with pytest.raises(InputError) as err:
        sidecar_mass(tmp_path / "pan.obj")
    assert err.value.source == str(tmp_path / "pan.mass.txt")
    assert str(err.value) == f"{tmp_path / 'pan.mass.txt'}: expected one positive number of kilograms, got {shown}"


def test_a_malformed_sidecar_costs_only_its_mesh(tmp_path, monkeypatch):
    import bigrasp.predict as P
    from bigrasp.grasp.predict_grasp import given_mass

    for name in ("pan", "pot"):
        (tmp_path / f"{name}.obj").write_text("")
    (tmp_path / "pan.mass.txt").write_text("abc")
    (tmp_path / "pot.mass.txt").write_text("1.6")
    got = {}

    class Models:
        def to(self, device):
            return self

    def after(path, out, ctx):
        got[path.stem] = given_mass(path, None, True)
        return []

    monkeypatch.setattr(P, "predict_mesh", lambda path, models, out_root, opts: (Path(out_root) / Path(path).stem, {}))
    written, errors = P.predict_many([tmp_path / "pan.obj", tmp_path / "pot.obj"], Models(), tmp_path / "out",
                                     P.PredictOptions(), after=after)
    assert got == {"pot": (1.6, "sidecar")}
    assert written == [str(tmp_path / "out" / "pot" / "contacts.json")]
    assert errors == [{"id": "pan", "source": str(tmp_path / "pan.mass.txt"),
                       "reason": "expected one positive number of kilograms, got 'abc'"}]


# --- --mass on the command line -----------------------------------------------------------------

def _args(*extra):
    return cli._parser().parse_args(["predict", "pan.obj", "pot.obj", "--out", "o", *extra])


def test_the_mass_flag_is_one_positive_number_of_kg():
    assert cli.predict_mass(_args()) is None
    assert cli.predict_mass(_args("--mass", "0.9")) == pytest.approx(0.9)
    assert cli.predict_mass(_args("--mass", "1e-1")) == pytest.approx(0.1)


@pytest.mark.parametrize("bad", ["0", "abc", "-2", "nan", "inf", ""])
def test_a_bad_mass_flag_is_rejected_with_a_clear_message(bad):
    with pytest.raises(InputError) as err:
        cli.predict_mass(_args("--mass", bad))
    assert str(err.value) == f"--mass: expected one positive number of kilograms, got {bad!r}"


def test_a_bad_mass_flag_is_one_error_line_before_any_work(capsys, monkeypatch):
    monkeypatch.setattr(cli, "_compose", lambda overrides: pytest.fail("composed the config"))
    assert cli.main(["predict", "pan.obj", "--out", "o", "--simulate", "--mass", "0"]) == 1
    assert capsys.readouterr().err == "error: --mass: expected one positive number of kilograms, got '0'\n"


def test_parse_mass_names_its_source():
    assert parse_mass("  2.5 # kg\n", "x.mass.txt") == 2.5
    with pytest.raises(InputError, match=r"^x\.mass\.txt: expected one positive number of kilograms, got '2,5'$"):
        parse_mass("2,5", "x.mass.txt")


# --- plausibility of a density-estimated mass ---------------------------------------------------

PAN = (0.28, 0.26, 0.05)   # m: a 28 cm frying pan's bounding box


def test_a_28cm_pan_at_30_grams_warns_and_at_1kg_does_not():
    warning = mass_plausibility(0.03, PAN, sidecar="pan.mass.txt")
    assert warning is not None
    assert warning.startswith("estimated mass 0.03 kg is implausibly light for a 0.28 x 0.26 x 0.05 m object")
    assert warning.endswith("pass --mass KG or a pan.mass.txt sidecar")
    assert mass_plausibility(1.0, PAN) is None


def test_the_bounds_are_the_box_volume_times_20_and_1500_kg_per_m3():
    assert PLAUSIBLE_BOX_DENSITY == (20.0, 1500.0)
    v = 0.1 ** 3                                   # a 10 cm cube: 0.02 .. 1.5 kg
    assert mass_plausibility(0.021, (0.1, 0.1, 0.1)) is None
    assert mass_plausibility(1.49, (0.1, 0.1, 0.1)) is None
    assert "light" in mass_plausibility(0.019, (0.1, 0.1, 0.1))
    assert "heavy" in mass_plausibility(1500 * v * 1.01, (0.1, 0.1, 0.1))
    assert mass_plausibility(0.1, (0.0, 0.1, 0.1)) is None       # a flat mesh: no box, no verdict


def test_every_real_ycb_mass_is_plausible_for_its_scan(tmp_path):
    """The packaged YCB table's masses against the vendored scans (tests/data/ycb_meshes.npz)."""
    import trimesh

    from bigrasp.grasp.masses import DEFAULT_YCB_SOURCES
    from bigrasp.sim.object_body import load_ycb_masses
    from tests.conftest import write_ycb_objs

    table = {k: v for k, v in load_ycb_masses(DEFAULT_YCB_SOURCES).items() if "/" not in k}   # by stem
    scans = {p.stem: p for p in write_ycb_objs(tmp_path)}
    assert len(table) >= 10 and set(table) <= set(scans)
    for stem, kg in table.items():
        mesh = trimesh.load(scans[stem], force="mesh", process=False)
        assert mass_plausibility(kg, mesh.extents) is None, stem


def test_the_hook_warns_on_an_implausible_density_estimate_only(tmp_path):
    from types import SimpleNamespace

    import trimesh

    from bigrasp.sim.object_body import ObjectBodyConfig
    from bigrasp.grasp.predict_grasp import density_mass_warning

    mesh_m = tmp_path / "pan.obj"
    box = trimesh.creation.box(extents=PAN)
    box.export(mesh_m)

    def study(density, masses=None):
        return SimpleNamespace(masses=masses or {}, ycb_sources=None,
                               lift=SimpleNamespace(object=ObjectBodyConfig(density=density, cache_dir=str(tmp_path / "c"))))

    warning = density_mass_warning(Path("scans/pan.ply"), mesh_m, box.extents, study(5.0))   # 5 kg/m^3: ~18 g
    assert warning is not None and "implausibly light" in warning and "pan.mass.txt" in warning
    assert density_mass_warning(Path("pan.ply"), mesh_m, box.extents, study(500.0)) is None   # ~1.8 kg
    assert density_mass_warning(Path("pan.ply"), mesh_m, box.extents, study(5.0, {"unknown": 0.9})) is None  # a table mass
