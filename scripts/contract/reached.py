"""Which operations of an OpenAPI document a schemathesis run reached with something else than 404.

Reads the document and the run's HAR file; prints, per operation, the statuses it got, and exits 1
when an operation was never answered with anything but 404 (a tester that never got past "not
found" there). Usage: reached.py <openapi.json> <run.har>
"""

import collections
import json
import re
import sys
import urllib.parse

doc = json.load(open(sys.argv[1]))
har = json.load(open(sys.argv[2]))

operations = []
for path, item in doc["paths"].items():
    pattern = re.compile("^" + re.sub(r"\{[^}]+\}", "[^/]+", re.escape(path).replace(r"\{", "{").replace(r"\}", "}")) + "$")
    for method in item:
        if method in ("get", "put", "post", "delete", "patch", "head", "options"):
            operations.append((method.upper(), path, pattern))

statuses = collections.defaultdict(collections.Counter)
for entry in har["log"]["entries"]:
    method = entry["request"]["method"]
    path = urllib.parse.urlsplit(entry["request"]["url"]).path
    status = entry["response"]["status"]
    for m, template, pattern in operations:
        if m == method and pattern.match(path):
            statuses[(m, template)][status] += 1
            break

stuck = []
for m, template, _ in operations:
    got = statuses[(m, template)]
    line = ", ".join(f"{s}×{n}" for s, n in sorted(got.items()))
    print(f"{m:6} {template}: {line or 'never called'}")
    if not any(s != 404 for s in got):
        stuck.append(f"{m} {template}")
if stuck:
    print(f"{len(stuck)} operations answered only 404: " + ", ".join(stuck))
    sys.exit(1)
print(f"every one of the {len(operations)} operations was reached past 404")
