"""Reading hand-written YAML files and turning pydantic's errors into one line in the file's terms.

Shared by the scene and the experiment files: a safe loader that refuses duplicate keys and reads
`2e-2` as a number (YAML 1.2, not 1.1's string), the first error's key path written as in the
file (`obstacles[1] (table).box`), and for a misspelt key the closest valid one.
"""

import difflib
import re
from pathlib import Path

from typing import Annotated

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .errors import InputFileError

Real = Annotated[float, Field(strict=True)]  # a number as written: no string or bool coerced
# A name the tool turns into file names and URDF text: letters, digits, _ . - (not first); no '--'.
Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9_]([A-Za-z0-9_.]|-[A-Za-z0-9_.])*-?$", max_length=64)]
MAX_NESTING = 40  # mapping/list depth; deeper is not a hand-written file (and would exhaust the stack)
MAX_VALUES = 1_000_000  # mappings, lists and values, aliases expanded; more is not a hand-written file

_YAML12_FLOAT = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$")


class _FileLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice (YAML keeps the last silently)."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key '{key}' (first on line {seen[key] + 1})", key_node.start_mark
                )
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


_FileLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?([0-9]+(\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


class FileModel(BaseModel):
    """Base of the models of hand-written files: unknown keys, NaN and infinity refused; frozen."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def read_yaml_mapping(path: Path, error: type[InputFileError], expected: str) -> dict:
    """The mapping in the YAML file `path`; `error` (file, key, problem, fix) otherwise."""
    if not path.is_file():
        raise error(path, "", "is a folder, not a file" if path.is_dir() else "file not found", "check the path")
    try:
        raw = yaml.load(path.read_text(encoding="utf-8"), Loader=_FileLoader)
    except OSError as problem:
        raise error(path, "", f"cannot be read ({problem.strerror})", "check its permissions") from None
    except RecursionError:
        raise error(path, "", "nested too deeply to read", f"a scene or experiment needs at most {MAX_NESTING} levels") from None
    except yaml.YAMLError as problem:
        mark = getattr(problem, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        text = getattr(problem, "problem", None) or str(problem).splitlines()[0]
        raise error(path, where, f"malformed YAML: {text}", "fix the syntax") from None
    except UnicodeDecodeError:
        raise error(path, "", "not a UTF-8 text file", "give a YAML file") from None
    if not isinstance(raw, dict):
        raise error(path, "", f"the file must hold a YAML mapping ({expected})")
    depth, values = _size(raw)
    if depth > MAX_NESTING:
        raise error(path, "", f"nested more than {MAX_NESTING} levels deep", "a scene or experiment needs only a few levels")
    if values > MAX_VALUES:
        raise error(path, "", f"holds more than {MAX_VALUES:,} values (YAML aliases expanded)", "write the file without repeating aliases")
    return raw


def _size(node) -> tuple[int, int]:
    """(nesting depth of mappings and lists, number of values with aliases expanded), without
    recursion; the count stops past `MAX_VALUES` (an alias bomb expands to billions)."""
    deepest, values, stack = 0, 0, [(node, 1)]
    while stack and values <= MAX_VALUES:
        node, depth = stack.pop()
        children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        deepest = max(deepest, depth)
        values += 1 + len(children)
        if depth <= MAX_NESTING:
            stack.extend((child, depth + 1) for child in children if isinstance(child, (dict, list)))
    return deepest, values


def validate(model: type[BaseModel], raw: dict, path: Path, error: type[InputFileError]):
    """`model` validated from `raw`, or `error` naming the first bad key as written in the file."""
    try:
        return model.model_validate(raw)
    except ValidationError as failure:
        raise error(path, *describe(failure, raw, model)) from None


def describe(failure: ValidationError, raw, model: type[BaseModel]) -> tuple[str, str, str]:
    """(key path, problem, fix) of the first validation error, an unknown key before all others.

    A misspelt key is both unknown and, under its right name, missing: the unknown one names it.
    """
    errors = sorted(failure.errors(), key=lambda e: (e["type"] != "extra_forbidden", _wrong_branch(e)))
    first, key = errors[0], _key(errors[0], raw)
    for other in errors[1:]:  # of a union's branches, the one that went deepest into the value says most
        other_key = _key(other, raw)
        if other_key.startswith((key + "[", key + ".")):
            first, key = other, other_key
    loc = list(first["loc"])
    problem, fix = _problem_and_fix(first, errors, model)
    if first["type"] == "missing" and loc and isinstance(loc[-1], int):  # a list too short: name the list
        key = key_path(loc[:-1], raw)
    others = {_key(e, raw) for e in errors if e is first or not _twin_of(first, e, model)} - {key}
    others = {k for k in others if not k.startswith((key + "[", key + ".")) and not key.startswith((k + "[", k + "."))}
    if others:  # a union's branches report one value several times: count the other keys only
        fix = (fix + "; " if fix else "") + f"{len(others)} more problem(s) after this one"
    return key, problem, fix


def _key(error: dict, raw) -> str:
    return key_path(list(error["loc"]), raw, named=error["type"] in ("missing", "extra_forbidden"))


def _wrong_branch(error: dict) -> bool:
    """A union's branch for a number or a path that was given a list or a mapping
    (`suspension_force: [a, b, c]`, `required_paths: [{file: ...}]`): the other branch says more."""
    return error["type"] in ("float_type", "int_type", "path_type", "string_type") and isinstance(error.get("input"), (list, dict))


def _twin_of(first: dict, other: dict, model: type[BaseModel]) -> bool:
    """`other` is the right key reported missing where `first` is its misspelling."""
    if first["type"] != "extra_forbidden" or other["type"] != "missing" or first["loc"][:-1] != other["loc"][:-1]:
        return False
    allowed = _allowed_keys(model, list(first["loc"][:-1]))
    return difflib.get_close_matches(str(first["loc"][-1]), allowed, n=1) == [other["loc"][-1]]


def _problem_and_fix(error: dict, errors: list[dict], model: type[BaseModel]) -> tuple[str, str]:
    """What is wrong with the value and what to do, in the file's terms (no pydantic wording)."""
    kind, value, ctx, loc = error["type"], error.get("input"), error.get("ctx") or {}, list(error["loc"])
    if kind in ("float_type", "int_type", "float_parsing", "int_parsing") and isinstance(value, str):
        fix = "write the number without quotes" if _YAML12_FLOAT.match(value.strip()) else "write a number, e.g. 0.02"
        return f"'{value}' is text, not a number", fix
    if kind == "int_type" and isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{value} is not a whole number", "write a whole number, e.g. 3"
    if kind in ("float_type", "int_type"):
        return f"{_shown(value)} is not a number", "write a number, e.g. 0.02"
    if kind == "literal_error":
        choices = re.findall(r"'([^']*)'", ctx.get("expected", ""))
        close = difflib.get_close_matches(str(value), choices, n=1)
        return f"'{value}' is not one of the choices", (f"did you mean '{close[0]}'? " if close else "") + f"use one of: {', '.join(choices)}"
    if kind == "finite_number":
        return f"{value} is not a finite number", "give a finite number (not .nan or .inf)"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        relation = {"greater_than": "above", "greater_than_equal": "at least", "less_than": "below", "less_than_equal": "at most"}[kind]
        return f"{value} is out of range", f"give a value {relation} {next(iter(ctx.values()))}"
    if kind == "string_pattern_mismatch":
        return f"'{value}' is not a usable name", "use letters, digits and _ . - (not first, no '--'), at most 64 characters"
    if kind == "extra_forbidden":
        allowed = _allowed_keys(model, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        return "unknown key", (f"did you mean '{close[0]}'? " if close else "") + f"allowed here: {', '.join(allowed)}"
    if kind == "missing" and loc and isinstance(loc[-1], int):
        needed = 1 + max(e["loc"][-1] for e in errors if e["type"] == "missing" and list(e["loc"][:-1]) == loc[:-1])
        return f"has {len(value)} value(s), needs {needed}", f"give {needed} values, e.g. [{', '.join(['0.0'] * needed)}]"
    if kind == "missing":
        return "required key is missing", "add it"
    if kind in ("too_short", "too_long"):
        bound = ctx.get("min_length", ctx.get("max_length"))
        return f"has {ctx.get('actual_length')} item(s)", f"give {'at least' if kind == 'too_short' else 'at most'} {bound}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        allowed = _allowed_keys(model, loc + ["*"])
        return f"{_shown(value)} is not a mapping of keys", "write it as key: value" + (f" with keys {', '.join(allowed)}" if allowed else "")
    if kind in ("list_type", "tuple_type"):
        return f"{_shown(value)} is not a list", "write it as a YAML list, [a, b] or one '- ' item a line"
    if kind == "string_type":
        return f"{_shown(value)} is not text", "write a name or text"
    if kind in ("path_type", "path_parsing"):
        return f"{_shown(value)} is not a file path", "write the path as text, e.g. meshes/part.stl"
    return error["msg"].removeprefix("Value error, "), ""


def _shown(value) -> str:
    """A value as the file's author wrote it (YAML words, not Python's)."""
    if value is None:
        return "an empty value"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    text = str(value)
    return text if len(text) <= 20 else f"{text[:8]}...({len(text)} digits)" if text.isdigit() else text[:20] + "..."


def key_path(loc, raw, named: bool = False) -> str:
    """`loc` as written in the file, list items named by their `name` key where they have one.

    pydantic's own steps (union branches such as `constrained-float` or `tuple[float, float]`,
    never keys of the file) are left out: a key step not in the file is kept only as the last one
    of an error that `named` it (a missing or unknown key).
    """
    parts, node = [], raw
    for index, part in enumerate(loc):
        last = index == len(loc) - 1 and named
        if isinstance(part, str) and not (isinstance(node, dict) and (part in node or last)):
            continue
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
