"""The README's walkthrough through a client generated from `/openapi.json` (scripts/client.sh).

Every step goes through the generated `mtgp_client` package; each answer that does not store
anything is compared with the same request sent as plain HTTP, so the numbers the client hands
back are the service's. Usage: walkthrough.py <base url> <simulator CSV>
"""

import csv
import json
import sys
import time
import urllib.request

from mtgp_client import Client
from mtgp_client.api.datasets import create_dataset, upload_observations
from mtgp_client.api.models import adapt, create_model, evaluate, get_model, model_tasks, predict
from mtgp_client.api.oip import infer
from mtgp_client.models import (
    AdaptRequest,
    CreateDataset,
    EvaluateRequest,
    InferRequest,
    ModelConfig,
    ObservationsUpload,
    PredictRequest,
)

BASE, CSV_PATH = sys.argv[1], sys.argv[2]
client = Client(base_url=BASE, raise_on_unexpected_status=True)


def plain(path, body):
    """The same request without the client: POST JSON, parse the JSON answer."""
    request = urllib.request.Request(
        BASE + path, data=json.dumps(body).encode(), headers={"content-type": "application/json"}
    )
    with urllib.request.urlopen(request) as answer:
        return json.load(answer)


def expect(response, status):
    if response.status_code != status:
        raise SystemExit(f"expected {status}, got {response.status_code}: {response.content[:500]!r}")
    return response.parsed


def same(step, generated, raw):
    if generated.to_dict() != raw:
        raise SystemExit(f"{step}: the client's answer differs from plain HTTP\n{generated.to_dict()}\n{raw}")
    print(f"{step}: the client's answer is the service's")


with open(CSV_PATH, newline="") as f:
    reader = csv.DictReader(f)
    columns = [c for c in reader.fieldnames if c != "task"]
    rows = [{"task": r.pop("task"), "values": {k: float(v) for k, v in r.items()}} for r in reader]
train_rows = [r for r in rows if r["task"] != "430g"]
new_rows = [r for r in rows if r["task"] == "430g"]

dataset = expect(create_dataset.sync_detailed(client=client, body=CreateDataset.from_dict(
    {"name": "bha-small", "columns": columns})), 201)
inserted = expect(upload_observations.sync_detailed(
    "bha-small", client=client, create_tasks=True,
    body=ObservationsUpload.from_dict({"observations": train_rows})), 201)
assert inserted.inserted == len(train_rows), inserted
print(f"dataset {dataset.name}: {inserted.inserted} rows through the client")

model = expect(create_model.sync_detailed(client=client, body=ModelConfig.from_dict(
    {"dataset": "bha-small", "name": "fwd-c4", "inputs": ["p1"], "outputs": ["c4"],
     "restarts": 3, "seed": 7})), 202)
deadline = time.monotonic() + 300
while True:
    model = expect(get_model.sync_detailed(model.id, client=client), 200)
    status = str(model.status.value if hasattr(model.status, "value") else model.status)
    if status == "ready":
        break
    if status in ("failed", "cancelled") or time.monotonic() > deadline:
        raise SystemExit(f"model {model.id}: {status}")
    time.sleep(0.2)
print(f"model {model.id} ready")

request = {"task": "600g", "inputs": [[0.3], [0.9]]}
predicted = expect(predict.sync_detailed(model.id, client=client, body=PredictRequest.from_dict(request)), 200)
same("predict", predicted, plain(f"/v1/models/{model.id}/predict", request))
for output in predicted.outputs.additional_properties.values():
    assert len(output.mean) == 2 and all(v > 0 for v in output.variance), output

tasks = expect(model_tasks.sync_detailed(model.id, client=client), 200)
with urllib.request.urlopen(f"{BASE}/v1/models/{model.id}/tasks") as answer:
    same("tasks", tasks, json.load(answer))

observed = [{"values": r["values"]} for r in (new_rows[0], new_rows[25], new_rows[50])]
child = expect(adapt.sync_detailed(model.id, client=client, body=AdaptRequest.from_dict(
    {"task": "430g", "attributes": {"load_g": 430}, "observations": observed})), 201)
child_status = str(child.status.value if hasattr(child.status, "value") else child.status)
assert child_status == "ready", child_status
print(f"adapted child {child.id} ready")

held_out = [{"values": {"p1": r["values"]["p1"], "c4": r["values"]["c4"]}} for r in new_rows[1:50:7]]
request = {"task": "430g", "observations": held_out}
scores = expect(evaluate.sync_detailed(child.id, client=client, body=EvaluateRequest.from_dict(request)), 200)
same("evaluate", scores, plain(f"/v1/models/{child.id}/evaluate", request))

request = {"parameters": {"task": "430g"},
           "inputs": [{"name": "x", "datatype": "FP64", "shape": [2, 1], "data": [0.3, 0.9]}]}
inferred = expect(infer.sync_detailed(child.id, client=client, body=InferRequest.from_dict(request)), 200)
same("infer", inferred, plain(f"/v2/models/{child.id}/infer", request))
print("the walkthrough ran through the generated client")
