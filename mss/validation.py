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
        raise error(path, "", "file not found", "check the path")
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
    if _depth(raw) > MAX_NESTING:
        raise error(path, "", f"nested more than {MAX_NESTING} levels deep", "a scene or experiment needs only a few levels")
    return raw


def _depth(node) -> int:
    """Nesting depth of mappings and lists, without recursion."""
    deepest, stack = 0, [(node, 1)]
    while stack:
        node, depth = stack.pop()
        children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        deepest = max(deepest, depth)
        if depth <= MAX_NESTING:
            stack.extend((child, depth + 1) for child in children if isinstance(child, (dict, list)))
    return deepest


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
    errors = sorted(failure.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first, key = errors[0], key_path(list(errors[0]["loc"]), raw)
    for other in errors[1:]:  # of a union's branches, the one that went deepest into the value says most
        other_key = key_path(list(other["loc"]), raw)
        if other_key.startswith((key + "[", key + ".")):
            first, key = other, other_key
    loc = list(first["loc"])
    problem = first["msg"].removeprefix("Value error, ")
    fix = ""
    if first["type"] in ("float_type", "int_type", "float_parsing") and isinstance(first.get("input"), str):
        text = first["input"]
        problem = f"'{text}' is text, not a number"
        fix = "write the number without quotes" if _YAML12_FLOAT.match(text.strip()) else "write a number, e.g. 0.02"
    elif first["type"] == "string_pattern_mismatch":
        problem = f"'{first.get('input')}' is not a usable name"
        fix = "use letters, digits and _ . - (not first, no '--'), at most 64 characters"
    if first["type"] == "extra_forbidden":
        allowed = _allowed_keys(model, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        problem = "unknown key"
        fix = (f"did you mean '{close[0]}'? " if close else "") + f"allowed here: {', '.join(allowed)}"
    elif first["type"] == "missing":
        problem = "required key is missing"
        fix = "add it"
    if len(errors) > 1:
        fix = (fix + "; " if fix else "") + f"{len(errors) - 1} more problem(s) after this one"
    return key, problem, fix


def key_path(loc, raw) -> str:
    """`loc` as written in the file, list items named by their `name` key where they have one.

    pydantic's own steps (union branches such as `constrained-float` or `tuple[float, float]`,
    never keys of the file) are left out: a key step not in the file is kept only as the last one
    (a missing key).
    """
    parts, node = [], raw
    for index, part in enumerate(loc):
        last = index == len(loc) - 1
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
