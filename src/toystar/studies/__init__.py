"""The shipped studies (package data).

- ``seed``: the report's Table 1 as run files, run1.toml ... run7.toml.
- ``seed-plus``: the report's runs 6 and 7 and the fast head-on collision
  of the physics issue, each with the report's physics and with adaptive h,
  Cullen & Dehnen viscosity, the ideal gas and Courant steps
  (``seed_plus/*_plus.toml``), run in pairs: run6, run6_plus, run7,
  run7_plus, headon, headon_plus.
"""

from importlib.resources import files

#: study name -> what it holds (for the CLI's help)
STUDIES = {
    "seed": "the report's Table 1 (runs 1-7)",
    "seed-plus": "runs 6, 7 and a fast head-on collision, report physics beside full physics",
}


def study_files(name="seed"):
    """Paths of the run files of study ``name`` (:data:`STUDIES`), in run order."""
    here = files(__name__)
    if name == "seed":
        return [here / f"run{i}.toml" for i in range(1, 8)]
    if name == "seed-plus":
        plus = here / "seed_plus"
        return [
            here / "run6.toml", plus / "run6_plus.toml",
            here / "run7.toml", plus / "run7_plus.toml",
            plus / "headon.toml", plus / "headon_plus.toml",
        ]  # fmt: skip
    raise KeyError(name)


def study_pairs(name):
    """(report-physics run, full-physics run) folder names compared side by side."""
    if name == "seed-plus":
        return [("run6", "run6_plus"), ("run7", "run7_plus"), ("headon", "headon_plus")]
    return []
