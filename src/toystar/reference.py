"""The run-file reference, generated from the configuration schema.

:func:`markdown` writes every key of :class:`toystar.config.RunConfig` and
:class:`toystar.config.Body` (its meaning, default and allowed values) from
the pydantic schema, so the reference cannot drift from what the validator
accepts; ``docs/run-file.md`` is its output (``toystar reference --out
docs/run-file.md``), and a test fails when the file is stale.
"""

import json

from .config import Body, RunConfig
from .integrators import INTEGRATORS
from .kernels import KERNELS

#: allowed values of the keys whose type the schema cannot state (numbers or words)
FREE_FORM = {
    "smoothing_length": 'a number > 0 (fixed h), "report", "adaptive", "file"',
    "dt": 'a number > 0, "courant"',
    "gravity": 'a number >= 0, "equilibrium"',
    "kernel": ", ".join(f'"{k}"' for k in KERNELS),
    "integrator": ", ".join(f'"{k}"' for k in INTEGRATORS),
}


def _number(s):
    return f"{s:g}" if isinstance(s, float) else str(s)


def _one(schema):
    """Allowed values of one (non-null) JSON-schema alternative."""
    if "enum" in schema:
        return ", ".join(json.dumps(v) for v in schema["enum"])
    kind = schema.get("type")
    if kind == "boolean":
        return "true, false"
    if kind == "array":
        item = schema.get("items", {}).get("type", "value")
        return f"a list of {item}s"
    if kind in ("number", "integer"):
        word = "an integer" if kind == "integer" else "a number"
        bounds = []
        for key, op in (("exclusiveMinimum", ">"), ("minimum", ">="), ("exclusiveMaximum", "<"), ("maximum", "<=")):
            if key in schema and not (key == "maximum" and schema[key] >= 1e100):
                bounds.append(f"{op} {_number(schema[key])}")
        return word + (" " + ", ".join(bounds) if bounds else "")
    if kind == "string":
        return "text"
    return "any"


def allowed(name, prop):
    if name in FREE_FORM:
        return FREE_FORM[name]
    options = prop.get("anyOf", [prop])
    parts = [_one(o) for o in options if o.get("type") != "null"]
    return "; ".join(parts)


def _default(name, field):
    if field.is_required():
        return "(required)"
    if field.default is None:
        return "(unset)"
    return f"`{json.dumps(field.default)}`"


def _table(model, schema_props):
    rows = ["| key | meaning | default | allowed |", "| --- | --- | --- | --- |"]
    for name, field in model.model_fields.items():
        prop = schema_props.get(name, {})
        text = (field.description or "").replace("|", "\\|")
        rows.append(f"| `{name}` | {text} | {_default(name, field)} | {allowed(name, prop).replace('|', '/')} |")
    return "\n".join(rows)


def markdown() -> str:
    """The run-file reference as Markdown."""
    schema = RunConfig.model_json_schema()
    body_props = schema["$defs"]["Body"]["properties"]
    return "\n".join(
        [
            "# Run-file reference",
            "",
            "<!-- Generated from toystar.config by `toystar reference --out docs/run-file.md`; do not edit. -->",
            "",
            "A run file is TOML: the keys below at the top level, and one `[[body]]` table per star",
            '(or `initial_conditions = "FILE.h5"` instead of the tables). Every key is optional',
            "unless marked required; `toystar show-config RUN.toml` prints a file's resolved values.",
            "Units are toystar's code units (G does not appear: the gravity is the linear g of eq. 17).",
            "",
            "## Top-level keys",
            "",
            _table(RunConfig, schema["properties"]),
            "",
            "## `[[body]]` keys",
            "",
            _table(Body, body_props),
            "",
        ]
    )
