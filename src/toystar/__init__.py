"""toystar: smoothed particle hydrodynamics of polytropic toy stars in 1, 2 and 3D.

The Python API (:mod:`toystar.api`) reads like the command line::

    import toystar
    cfg = toystar.load_config("star.toml").model_copy(update={"steps": 100})
    run = toystar.run(cfg, out="runs/star")      # out=None: in memory only
    snap = toystar.load("runs/star/snapshots/snap_0010.h5")
    image = toystar.render(snap, "rho")          # a Render: grid, extent, label
    toystar.export(snap, "splash")               # or "csv"; toystar.to_sarracen(snap)
"""

__version__ = "0.1.0"

_API = {
    "RunConfig": ("config", "RunConfig"),
    "ConfigError": ("config", "ConfigError"),
    "load_config": ("config", "load_config"),
    "parse_config": ("config", "parse_config"),
    "run": ("api", "run"),
    "restart": ("api", "restart"),
    "parameter_sweep": ("api", "parameter_sweep"),
    "load": ("api", "load"),
    "load_run": ("api", "load_run"),
    "Snapshot": ("api", "Snapshot"),
    "Run": ("api", "Run"),
    "render": ("rendering", "render"),
    "export": ("exports", "export"),
    "to_sarracen": ("exports", "to_sarracen"),
    "to_yt": ("exports", "to_yt"),
    "write_initial_conditions": ("io.initial", "write_initial_conditions"),
}
__all__ = sorted(_API)


def __getattr__(name):
    """The API names, imported on first use (``import toystar`` stays light)."""
    if name in _API:
        import importlib

        module, attr = _API[name]
        value = getattr(importlib.import_module(f".{module}", __name__), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'toystar' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
