"""Run-file validation: every malformed file gets one message naming key, value and what is allowed."""

import re
import subprocess
import sys

import pytest

from toystar.config import ConfigError, dumps_config, loads_config

GOOD = """
dim = 2
kernel = "cubic"
dt = 0.04
steps = 20
output_every = 5
[[body]]
n_particles = 50
mass = 2.0
radius = 0.75
center = [0.0, 0.0]
velocity = [0.0, 0.0]
"""


def _with(line=None, body=None, replace=None):
    text = GOOD
    if replace:
        for old, new in replace.items():
            assert old in text
            text = text.replace(old, new)
    if line:
        text = line + "\n" + text
    if body:
        text = text + body + "\n"
    return text


# (run-file text, substrings the message must contain)
CATALOGUE = [
    (_with("colour = 'red'"), ["unknown key 'colour'", "allowed keys"]),
    (_with(body="spin = 1.0"), ["unknown key 'body[0].spin'", "allowed keys"]),
    (_with("kernal = 'cubic'"), ["unknown key 'kernal'; did you mean 'kernel'?", "allowed keys"]),
    (_with(body="centre = [1.0, 0.0]"), ["unknown key 'body[0].centre'; did you mean 'center'?"]),
    (_with(replace={"dim = 2": "dim = 4"}), ["'dim'", "4", "1, 2 or 3"]),
    (_with(replace={"dim = 2": "dim = 0"}), ["'dim'", "0"]),
    (_with(replace={"dim = 2": 'dim = "2"'}), ["'dim'", "'2'"]),
    (_with(replace={'kernel = "cubic"': 'kernel = "sextic"'}), ["'kernel'", "'sextic'", "cubic", "wendland_c4"]),
    (_with(replace={"dt = 0.04": "dt = 0.0"}), ["'dt'", "0.0", "> 0", '"courant"']),
    (_with(replace={"dt = 0.04": "dt = -0.1"}), ["'dt'", "-0.1", "> 0"]),
    (_with(replace={"dt = 0.04": "dt = nan"}), ["'dt'", "nan", "finite"]),
    (_with(replace={"dt = 0.04": "dt = inf"}), ["'dt'", "inf", "finite"]),
    (_with(replace={"dt = 0.04": 'dt = "fast"'}), ["'dt'", "'fast'", "number", '"courant"']),
    (_with(replace={"dt = 0.04": 'dt = "courant"'}), ["'t_end'", "required", '"courant"']),
    (
        _with("t_end = 1.0\noutput_interval = 0.1\nsmoothing_length = 0.1", replace={"dt = 0.04": 'dt = "courant"'}),
        ["'steps'", "fixed dt", "t_end"],
    ),
    (_with("t_end = 1.0"), ["'t_end'", '"courant"', "steps"]),
    (
        _with(
            "t_end = 1.0\noutput_interval = 2.0\nsmoothing_length = 0.1",
            replace={"dt = 0.04": 'dt = "courant"', "steps = 20\noutput_every = 5\n": ""},
        ),
        ["'output_interval'", "2.0", "<= t_end"],
    ),
    (
        _with(
            "t_end = 1.0\noutput_interval = 1e-9\nsmoothing_length = 0.1",
            replace={"dt = 0.04": 'dt = "courant"', "steps = 20\noutput_every = 5\n": ""},
        ),
        ["'output_interval' = 1e-09", "gives 1e+09 snapshots to t_end = 1; at most 100000"],
    ),
    (
        _with(
            "t_end = 1.0\noutput_interval = 0.5",
            replace={"dt = 0.04": 'dt = "courant"', "steps = 20\noutput_every = 5\n": ""},
        ),
        ["'smoothing_length'", "'report'", "numeric dt"],
    ),
    (_with("eta = 1.3"), ["'eta'", "1.3", '"adaptive"']),
    (_with('smoothing_length = "adaptive"\neta = 0.1'), ["'eta'", "0.1", "greater than or equal to 0.5"]),
    (_with("courant = 0"), ["'courant'", "0", "greater than 0"]),
    (_with("courant = 2.0"), ["'courant'", "2.0", "less than or equal to 1"]),
    (_with("t_end = -1.0", replace={"dt = 0.04": 'dt = "courant"'}), ["'t_end'", "-1.0", "greater than 0"]),
    (_with(replace={"steps = 20": "steps = 0"}), ["'steps'", "0", "greater than 0"]),
    (_with(replace={"steps = 20": "steps = 2.5"}), ["'steps'", "2.5", "integer"]),
    (_with(replace={"output_every = 5": "output_every = 50"}), ["'output_every'", "50", "<= steps (20)"]),
    (_with(replace={"output_every = 5": "output_every = -1"}), ["'output_every'", "-1"]),
    (
        _with(replace={"steps = 20\noutput_every = 5": "steps = 1000000000\noutput_every = 1"}),
        ["'output_every' = 1", "gives 1e+09 snapshots of 1000000000 steps; at most 100000"],
    ),
    (_with("k = 0"), ["'k'", "0", "greater than or equal to 1e-100"]),
    (_with("k = -1.0"), ["'k'", "-1.0"]),
    (_with("n = 0"), ["'n'", "0", "greater than or equal to 0.1"]),
    (_with("n = 1e9"), ["'n'", "1000000000.0", "less than or equal to 100"]),
    (_with("k = 1e300"), ["'k'", "less than or equal to 1e+100"]),
    (_with("smoothing_length = 1e-9"), ["'smoothing_length'", "mean spacings", "0.05 to 1000"]),
    (_with(replace={"radius = 0.75": "radius = 1e-90"}), ["'gravity'", "eq. (22) overflows"]),
    (_with("n = -2.0"), ["'n'", "-2.0"]),
    (_with("damping = -1.0"), ["'damping'", "-1.0", "greater than or equal to 0"]),
    (_with("gravity = -3.0"), ["'gravity'", "-3.0", '"equilibrium"']),
    (_with('gravity = "strong"'), ["'gravity'", "'strong'", '"equilibrium"']),
    (_with("gravity = inf"), ["'gravity'", "inf"]),
    (_with("smoothing_length = 0.0"), ["'smoothing_length'", "0.0", '"report"']),
    (_with("smoothing_length = -0.1"), ["'smoothing_length'", "-0.1"]),
    (_with('smoothing_length = "auto"'), ["'smoothing_length'", "'auto'", '"report"']),
    (_with("smoothing_length = nan"), ["'smoothing_length'", "nan"]),
    (_with('neighbours = "tree"'), ["'neighbours'", "'tree'", "cells", "all_pairs"]),
    (_with('integrator = "rk4"'), ["'integrator'", "'rk4'", "leapfrog"]),
    (_with("gaussian_cutoff = 0"), ["'gaussian_cutoff'", "0"]),
    (_with("gaussian_cutoff = 0.5"), ["'gaussian_cutoff'", "0.5", "greater than or equal to 2"]),
    (_with("gaussian_cutoff = 20"), ["'gaussian_cutoff'", "20", "less than or equal to 8"]),
    (_with("seed = -5"), ["'seed'", "-5"]),
    (_with("threads = -1"), ["'threads'", "-1"]),
    (_with(replace={"n_particles = 50": "n_particles = 0"}), ["'body[0].n_particles'", "0", "greater than 0"]),
    (_with(replace={"n_particles = 50": "n_particles = -10"}), ["'body[0].n_particles'", "-10"]),
    (_with(replace={"n_particles = 50": "n_particles = 5.5"}), ["'body[0].n_particles'", "5.5", "integer"]),
    (_with(replace={"mass = 2.0": "mass = 0.0"}), ["'body[0].mass'", "0.0", "greater than or equal to 1e-100"]),
    (_with(replace={"mass = 2.0": "mass = -2.0"}), ["'body[0].mass'", "-2.0"]),
    (_with(replace={"radius = 0.75": "radius = 0"}), ["'body[0].radius'", "0", "greater than or equal to 1e-100"]),
    (_with(replace={"radius = 0.75": "radius = nan"}), ["'body[0].radius'", "nan", "finite"]),
    (_with(replace={"center = [0.0, 0.0]": "center = [0.0]"}), ["'body[0].center'", "[0.0]", "dim = 2"]),
    (_with(replace={"center = [0.0, 0.0]": "center = [0.0, 0.0, 1.0]"}), ["'body[0].center'", "dim = 2"]),
    (_with(replace={"velocity = [0.0, 0.0]": "velocity = [1.0]"}), ["'body[0].velocity'", "[1.0]", "dim = 2"]),
    # at 1e12 (1e13 spacings out) double precision rounds the separations to 1e-4
    # spacings; at 1e300 all particles land on one point
    (
        _with(replace={"center = [0.0, 0.0]": "center = [1e12, 0.0]"}),
        ["'body[0].center'", "1e+12 from the origin", "at most 4.5e+09 spacings"],
    ),
    (_with(replace={"velocity = [0.0, 0.0]": "velocity = [nan, 0.0]"}), ["'body[0].velocity[0]'", "nan"]),
    (
        _with(body="[[body]]\nn_particles = 10\nradius = 0.5\ncenter = [0.5, 0.0]"),
        ["'body[1].center'", "overlaps body[0]", "allow_overlap"],
    ),
    (_with('eos = "isothermal"'), ["'eos'", "'isothermal'", "polytropic", "adiabatic"]),
    (_with('eos = "adiabatic"\ngamma = 1.0'), ["'gamma'", "1.0", "greater than 1"]),
    (_with('eos = "adiabatic"\ngamma = 1e9'), ["'gamma'", "less than or equal to 10"]),
    (_with("gamma = 1.4"), ["'gamma'", "1.4", 'eos = "adiabatic"', "1 + 1/n"]),
    (_with('viscosity = "sph"'), ["'viscosity'", "'sph'", "none", "monaghan"]),
    (_with("alpha = -1.0"), ["'alpha'", "-1.0", "greater than or equal to 0"]),
    (_with("alpha = 1e6"), ["'alpha'", "less than or equal to 10"]),
    (_with("beta = nan"), ["'beta'", "nan", "finite"]),
    (_with('viscosity_switch = "cullen_dehnen"'), ["'viscosity_switch'", "'cullen_dehnen'", '"monaghan"']),
    (_with('viscosity_switch = "balsara"'), ["'viscosity_switch'", "morris_monaghan", "cullen_dehnen"]),
    (_with("balsara = true"), ["'balsara'", "True", '"monaghan"']),
    (_with("balsara = 1"), ["'balsara'", "1", "boolean"]),
    (_with('viscosity = "monaghan"\nalpha_min = 0.2'), ["'alpha_min'", "0.2", "viscosity_switch"]),
    (
        _with('viscosity = "monaghan"\nviscosity_switch = "morris_monaghan"\nalpha_min = 2.0'),
        ["'alpha_min'", "2.0", "<= alpha_max (1)"],
    ),
    (_with('viscosity = "monaghan"\nviscosity_switch = "morris_monaghan"\nalpha_max = 11.0'), ["'alpha_max'", "11"]),
    (_with("conductivity = true"), ["'conductivity'", "True", '"adiabatic"']),
    (_with("h_max = 1.0"), ["'h_max'", "1.0", '"adaptive"']),
    (_with('smoothing_length = "adaptive"\nh_max = -1.0'), ["'h_max'", "-1.0", "greater than 0"]),
    # a cap below the starting h (here 1.2 (pi 0.75^2 / 50)^(1/2) = 0.226) pinned every h at 1e-300
    (_with('smoothing_length = "adaptive"\nh_max = 1e-300'), ["'h_max'", "below every starting h", "is 0.226"]),
    (_with('initial_conditions = "nowhere.h5"'), ["'initial_conditions'", "nowhere.h5", "replaces the [[body]]"]),
    ('dim = 2\ninitial_conditions = "nowhere.h5"\n', ["'initial_conditions'", "nowhere.h5", "no such file"]),
    (_with(replace={"[[body]]": "[[body]]\nlattice = 'hexagon'"}), ["'body[0].lattice'", "hexagonal"]),
    (_with(body="internal_energy = 1.0"), ["'body[0].internal_energy'", '"adiabatic"']),
    (_with('eos = "adiabatic"', body="internal_energy = -1.0"), ["'body[0].internal_energy'", "-1.0"]),
    ("dim = 2\n", ["'body'", "is required: one [[body]] table per star", "initial_conditions"]),
    (
        _with(replace={"[[body]]\nn_particles = 50": "[[body]]\nmass = 1.0"}).replace("mass = 2.0\n", ""),
        ["'body[0].n_particles' is missing"],
    ),
    ("dim = 2\nbody = []\n", ["'body'", "at least 1"]),
    ("dim = 2\n[[body]\nn_particles = 3\n", ["malformed TOML", "line 2", "column"]),
    ('dim = "2\n', ["malformed TOML", "line 1"]),
    ("dim = 2\ndim = 3\n", ["malformed TOML", "line 2"]),
    (_with("pair_cache = -1"), ["'pair_cache'", "-1", "greater than or equal to 0"]),
    (_with("pair_cache = 100000"), ["'pair_cache'", "100000", "less than or equal to 4096"]),
]


def test_catalogue_is_large_enough():
    assert len(CATALOGUE) >= 30


@pytest.mark.parametrize("text,expected", CATALOGUE, ids=[str(i) for i in range(len(CATALOGUE))])
def test_malformed_run_files_are_refused_with_a_clear_message(text, expected):
    with pytest.raises(ConfigError) as info:
        loads_config(text, "bad.toml")
    msg = str(info.value)
    assert msg.startswith("bad.toml: ")
    assert "\n" not in msg  # one message
    for part in expected:
        assert part in msg, f"{part!r} not in {msg!r}"


def test_good_file_parses_and_round_trips():
    cfg = loads_config(GOOD)
    again = loads_config(dumps_config(cfg))
    assert again.model_dump() == cfg.model_dump()
    assert cfg.body[0].center == [0.0, 0.0]


def test_a_run_shorter_than_the_default_output_every_writes_at_its_last_step():
    short = loads_config(_with(replace={"steps = 20\noutput_every = 5\n": "steps = 3\n"}))
    assert short.output_every == 3 and loads_config(dumps_config(short)).output_every == 3
    assert loads_config(_with(replace={"steps = 20\noutput_every = 5\n": "steps = 30\n"})).output_every == 10
    # given, it is the user's: refused past steps (the catalogue's case), not cut
    with pytest.raises(ConfigError, match="'output_every' = 10: must be <= steps"):
        loads_config(_with(replace={"steps = 20\noutput_every = 5\n": "steps = 3\noutput_every = 10\n"}))


def test_overlap_can_be_allowed():
    text = _with("allow_overlap = true", body="[[body]]\nn_particles = 10\nradius = 0.5\ncenter = [0.5, 0.0]")
    assert len(loads_config(text).body) == 2


@pytest.mark.parametrize("index", [0, 8, 13, 39, 47])
def test_cli_exits_2_and_creates_no_output_folder(tmp_path, index):
    text, expected = CATALOGUE[index]
    run_file = tmp_path / "bad.toml"
    run_file.write_text(text)
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "run", str(run_file), "--out", str(out)], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert expected[0] in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


BOX = """
dim = 2
dt = 0.01
steps = 10
output_every = 5
gravity = 0.0
[[body]]
n_particles = 200
shape = "box"
lower = [-1.0, 0.0]
upper = [0.0, 0.5]
lattice = "cubic"
"""


@pytest.mark.parametrize(
    "change,expected",
    [
        ({'shape = "box"': 'shape = "cone"'}, ["'body[0].shape'", "'cone'", "ball", "box"]),
        ({"lower = [-1.0, 0.0]\n": ""}, ["'body[0].lower'", "required", '"box"']),
        ({"upper = [0.0, 0.5]": "upper = [-2.0, 0.5]"}, ["'body[0].upper'", "must exceed lower"]),
        ({"upper = [0.0, 0.5]": "upper = [0.0]"}, ["'body[0].upper'", "dim = 2"]),
        ({"n_particles = 200": "n_particles = 201"}, ["'body[0].n_particles'", "201", "cubic lattice", "200"]),
        # a box 1e300 times longer than wide: the lattice's counts in three digits, not three hundred
        ({"upper = [0.0, 0.5]": "upper = [1e300, 0.5]"}, ["'body[0].n_particles'", "would (2e+151 x 1)"]),
        ({'lattice = "cubic"': 'lattice = "fcc"'}, ["'body[0].lattice'", "'fcc'", "random", "cubic"]),
        ({'shape = "box"\n': ""}, ["'body[0].lower'", '"box"']),
        (
            {"lower = [-1.0, 0.0]": "lower = [1e12, 0.0]", "upper = [0.0, 0.5]": "upper = [1000000000001.0, 0.5]"},
            ["'body[0].lower'", "1e+12 from the origin", "4.5e+09 spacings"],
        ),
    ],
)
def test_box_bodies_are_validated(change, expected):
    text = BOX
    for old, new in change.items():
        assert old in text
        text = text.replace(old, new)
    with pytest.raises(ConfigError) as info:
        loads_config(text, "box.toml")
    for part in expected:
        assert part in str(info.value)


def test_touching_boxes_do_not_overlap_but_overlapping_ones_do():
    second = '[[body]]\nn_particles = 200\nshape = "box"\nlower = [0.0, 0.0]\nupper = [1.0, 0.5]\nlattice = "cubic"\n'
    cfg = loads_config(BOX + second, "box.toml")
    assert [b.shape for b in cfg.body] == ["box", "box"]
    with pytest.raises(ConfigError, match="overlaps body"):
        loads_config(
            BOX + second.replace("lower = [0.0, 0.0]", "lower = [-0.1, 0.0]").replace("cubic", "random"), "box.toml"
        )


def test_the_pair_cache_default_is_the_traversals():
    # the run file's default budget is the one the Python API's traversals use
    from toystar.config import RunConfig
    from toystar.sph.build import Traversal

    assert RunConfig.model_fields["pair_cache"].default == Traversal.CACHE_BYTES


@pytest.mark.parametrize(
    "text,key,value",
    [
        ("n=1.5", "n", 1.5),
        ("steps = 30", "steps", 30),
        ("kernel=quintic", "kernel", "quintic"),
        ('smoothing_length="adaptive"', "smoothing_length", "adaptive"),
        ("balsara=true", "balsara", True),
        ("body[1].velocity=[-1, 0.5]", "body[1].velocity", [-1, 0.5]),
        ("kernel=[cubic, quintic]", "kernel", ["cubic", "quintic"]),
        ("initial_conditions=runs/a/snapshots/snap_0004.h5", "initial_conditions", "runs/a/snapshots/snap_0004.h5"),
        ("initial_conditions=../ic.h5", "initial_conditions", "../ic.h5"),
        ('eos=[adiabatic, "polytropic"]', "eos", ["adiabatic", "polytropic"]),
    ],
)
def test_set_options_read_toml_values_or_bare_words(text, key, value):
    from toystar.config import parse_setting

    got = parse_setting(text)
    assert got == (key, value) and type(got[1]) is type(value)


@pytest.mark.parametrize(
    "text,words",
    [("n", "expected KEY=VALUE"), ("=1", "expected KEY=VALUE"), ("velocity=[1,", "not a TOML value"),
     ("n=1.5.3", "not a TOML value"), ("kernel=[cubic, 1.5.3]", "not a TOML value"),
     ("v=[[1, 0], [a b]]", "not a TOML value")],
)  # fmt: skip
def test_malformed_set_options_are_refused(text, words):
    from toystar.config import parse_setting

    with pytest.raises(ConfigError, match=re.escape(words)):
        parse_setting(text)


def test_overrides_replace_keys_before_validation_and_name_themselves(tmp_path):
    from toystar.config import load_config

    path = tmp_path / "run.toml"
    path.write_text(GOOD)
    cfg = load_config(path, {"n": 1.5, "body[0].velocity": [0.5, 0.0], "eos": "adiabatic"})
    assert cfg.n == 1.5 and cfg.body[0].velocity == [0.5, 0.0]
    assert cfg.gamma == 1.0 + 1.0 / 1.5  # the derived default follows the new n
    assert load_config(path).model_dump() == loads_config(GOOD).model_dump()  # (the file is unchanged)
    with pytest.raises(ConfigError, match=re.escape("run.toml with n = -1.0: key 'n' = -1.0")):
        load_config(path, {"n": -1.0})
    with pytest.raises(ConfigError, match=re.escape("there is no body 4 (the run file has 1 [[body]] table, body 0)")):
        load_config(path, {"body[4].mass": 1.0})
