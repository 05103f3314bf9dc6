#!/usr/bin/python3
"""Checks lesson files against docs/lesson.schema.json (what an editor's YAML language server does).
Usage: validate_schema.py SCHEMA LESSON... ; exit 1 if one does not validate."""
import json, sys
import jsonschema, yaml

schema = json.load(open(sys.argv[1]))
jsonschema.Draft7Validator.check_schema(schema)
bad = 0
for path in sys.argv[2:]:
    errors = list(jsonschema.Draft7Validator(schema).iter_errors(yaml.safe_load(open(path, encoding="utf-8"))))
    for e in errors:
        print(f"{path}: {'/'.join(map(str, e.path))}: {e.message}")
    bad += bool(errors)
    print(f"{path}: {'ok' if not errors else 'INVALID'}")
sys.exit(1 if bad else 0)
