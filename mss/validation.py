"""Reading hand-written YAML files and turning pydantic's errors into one line in the file's terms.

Shared by the scene and the experiment files: safe loader, the first error's key path written as
in the file (`obstacles[1] (table).box`), and for a misspelt key the closest valid one.
"""

import difflib
from pathlib import Path

from typing import Annotated

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .errors import InputFileError

Real = Annotated[float, Field(strict=True)]  # a number as written: no string or bool coerced


class FileModel(BaseModel):
    """Base of the models of hand-written files: unknown keys, NaN and infinity refused; frozen."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def read_yaml_mapping(path: Path, error: type[InputFileError], expected: str) -> dict:
    """The mapping in the YAML file `path`; `error` (file, key, problem, fix) otherwise."""
    if not path.is_file():
        raise error(path, "", "file not found", "check the path")
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as problem:
        mark = getattr(problem, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        text = getattr(problem, "problem", None) or str(problem).splitlines()[0]
        raise error(path, where, f"malformed YAML: {text}", "fix the syntax") from None
    except UnicodeDecodeError:
        raise error(path, "", "not a UTF-8 text file", "give a YAML file") from None
    if not isinstance(raw, dict):
        raise error(path, "", f"the file must hold a YAML mapping ({expected})")
    return raw


def validate(model: type[BaseModel], raw: dict, path: Path, error: type[InputFileError]):
    """`model` validated from `raw`, or `error` naming the first bad key as written in the file."""
    try:
        return model.model_validate(raw)
    except ValidationError as failure:
        raise error(path, *describe(failure, raw, model)) from None


def describe(failure: ValidationError, raw, model: type[BaseModel]) -> tuple[str, str, str]:
    """(key path, problem, fix) of the first validation error."""
    first = failure.errors()[0]
    loc = list(first["loc"])
    key = key_path(loc, raw)
    problem = first["msg"].removeprefix("Value error, ")
    fix = ""
    if first["type"] == "extra_forbidden":
        allowed = _allowed_keys(model, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        problem = "unknown key"
        fix = (f"did you mean '{close[0]}'? " if close else "") + f"allowed here: {', '.join(allowed)}"
    elif first["type"] == "missing":
        problem = "required key is missing"
        fix = "add it"
    if len(failure.errors()) > 1:
        fix = (fix + "; " if fix else "") + f"{len(failure.errors()) - 1} more problem(s) after this one"
    return key, problem, fix


def key_path(loc, raw) -> str:
    """`loc` as written in the file, list items named by their `name` key where they have one."""
    parts, node = [], raw
    for part in loc:
        if isinstance(part, int):
            item = node[part] if isinstance(node, list) and part < len(node) else None
            name = item.get("name") if isinstance(item, dict) else None
            parts.append(f"[{part}]" + (f" ({name})" if isinstance(name, str) else ""))
        else:
            parts.append(("." if parts else "") + str(part))
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            node = None
    return "".join(parts) or "(top level)"


def _allowed_keys(model: type[BaseModel], loc) -> list[str]:
    """The keys a mapping at `loc` may hold, found by walking the models."""
    for part in loc:
        if isinstance(part, int) or model is None:
            continue
        if part not in model.model_fields:
            continue  # a dict key chosen by the user (e.g. an obstacle name)
        annotation = model.model_fields[part].annotation
        model = next((a for a in _leaves(annotation) if isinstance(a, type) and issubclass(a, BaseModel)), None)
    return list(model.model_fields) if model is not None else []


def _leaves(annotation):
    args = getattr(annotation, "__args__", None)
    if not args:
        return [annotation]
    return [leaf for arg in args for leaf in _leaves(arg)]
