-- Mixed traffic for the soak: single-point predictions of one model, with every UPLOAD_EVERY-th
-- request an upload of a few rows to another dataset. Environment: MODEL (the model id), UPLOAD_EVERY
-- (default 20), PREDICT_BODY, UPLOAD_BODY. At the end prints one machine-readable line: requests by
-- type, responses by status class, socket errors, requests/s and p99 in ms.
local model = os.getenv("MODEL") or "missing"
local every = tonumber(os.getenv("UPLOAD_EVERY") or "20")
local predict_body = os.getenv("PREDICT_BODY") or '{"task":"430g","inputs":[[0.5]]}'
local upload_body = os.getenv("UPLOAD_BODY")
  or '{"observations":[{"task":"t1","values":{"x":0.1,"y":1.0}},{"task":"t2","values":{"x":0.2,"y":2.0}}]}'

local threads = {}

function setup(thread)
  table.insert(threads, thread)
end

function init(args)
  sent = 0
  predicts = 0
  uploads = 0
  ok_predicts = 0
  ok_uploads = 0
  bad = 0
  last_bad = ""
end

function request()
  sent = sent + 1
  local headers = { ["Content-Type"] = "application/json" }
  if sent % every == 0 then
    uploads = uploads + 1
    return wrk.format("POST", "/v1/datasets/soak-up/observations?create_tasks=true", headers, upload_body)
  end
  predicts = predicts + 1
  return wrk.format("POST", "/v1/models/" .. model .. "/predict", headers, predict_body)
end

-- A predict answers 200 and an upload 201: the status tells which one succeeded.
function response(status, headers, body)
  if status == 200 then
    ok_predicts = ok_predicts + 1
  elseif status == 201 then
    ok_uploads = ok_uploads + 1
  else
    bad = bad + 1
    last_bad = status .. " " .. string.sub(body or "", 1, 200)
  end
end

function done(summary, latency, requests)
  local t = { predicts = 0, uploads = 0, ok_predicts = 0, ok_uploads = 0, bad = 0 }
  local last = ""
  for _, thread in ipairs(threads) do
    for k, _ in pairs(t) do
      t[k] = t[k] + thread:get(k)
    end
    if thread:get("last_bad") ~= "" then
      last = thread:get("last_bad")
    end
  end
  local e = summary.errors
  io.write(string.format(
    "RESULT predicts=%d uploads=%d ok_predicts=%d ok_uploads=%d bad_status=%d socket_errors=%d rps=%.0f p99_ms=%.2f\n",
    t.predicts, t.uploads, t.ok_predicts, t.ok_uploads, t.bad,
    e.connect + e.read + e.write + e.timeout, summary.requests / (summary.duration / 1e6),
    latency:percentile(99) / 1000))
  if last ~= "" then
    io.write("LAST_BAD " .. last .. "\n")
  end
end
