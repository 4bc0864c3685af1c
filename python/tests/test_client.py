"""The service client: round trips against a real `skillgraph serve`, problem+json mapping,
retries on 429/503 and timeouts against a stub, and a drift test against `openapi.yaml`."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
import pytest
import yaml

from skillgraph import skills
from skillgraph.client import (
    QUERY_PARAMETERS, ROUTES, ApiError, Client, Decision, Job, QueryResult, RankedSkill, SkillInfo,
)

from conftest import ROOT, SKILLS

FLOCKING_QUERY = dict(environment=["fixed", 6], family="flocking", task=[1, 0, 0.45, 3])


# --- against the real server -------------------------------------------------------------------


def test_skills_and_weights_round_trip(server) -> None:
    client = Client(server.base)
    library = json.loads((SKILLS / "library.json").read_text())
    page = client.skills(limit=500)
    assert page.total == len(library["skills"]) and len(page.items) == page.total
    assert all(isinstance(s, SkillInfo) for s in page.items)
    only = client.skills(family="adversarial", environment="fixed", limit=2)
    assert len(only.items) == 2 and all(s.family == "adversarial" for s in only.items)
    info = client.skill("floc_3_fixed")
    assert (info.family, info.obs_dim, info.act_dim, info.status) == ("flocking", 28, 2, "active")
    served = skills.Skill.from_bytes(client.weights("floc_3_fixed"), "floc_3_fixed")
    local = skills.load(SKILLS / "floc_3_fixed.safetensors")
    obs = np.random.default_rng(0).normal(size=(50, 28)).astype(np.float32)
    np.testing.assert_array_equal(served.act(obs), local.act(obs))


def test_query_and_act_round_trip(server) -> None:
    client = Client(server.base)
    answer = client.query(**FLOCKING_QUERY)
    assert isinstance(answer, QueryResult) and isinstance(answer.decision, Decision)
    assert answer.decision.kind in ("select", "blend", "refine")
    assert answer.ranking and isinstance(answer.ranking[0], RankedSkill)
    named = client.query("boundary=fixed,length=6", "flocking", "v_max=1,v_min=0,d_ref=0.45,r_perc=3")
    assert named.decision == answer.decision

    obs = np.random.default_rng(1).normal(size=(4, 7, 28)).astype(np.float32)
    acted = client.act(obs, skills=answer.decision)
    assert acted.actions.shape == (4, 7, 2) and acted.actions.dtype == np.float64
    members = [(skills.load(SKILLS / f"{m.skill}.safetensors"), m.weight) for m in acted.skills]
    local = skills.blend(members, obs.reshape(-1, 28)).reshape(4, 7, 2)
    assert np.abs(acted.actions - local).max() <= 1e-6

    via_query = client.act(obs[0], query=FLOCKING_QUERY)
    assert via_query.query is not None and via_query.query.decision == answer.decision
    np.testing.assert_array_equal(via_query.actions, acted.actions[0])
    by_name = client.act(obs[0], skills={"floc_3_fixed": 0.5, "floc_5_fixed": 0.5})
    assert [m.skill for m in by_name.skills] == ["floc_3_fixed", "floc_5_fixed"]


def test_upload_and_jobs(server) -> None:
    weights = (SKILLS / "floc_5_fixed.safetensors").read_bytes()
    metadata = {
        "name": "python_upload",
        "environment": "fixed",
        "task": {"family": "flocking",
                 "features": {"v_max": 1, "v_min": 0, "d_ref": 0.55, "r_perc": 3}},
        "obs_dim": 28,
        "act_dim": 2,
        "provenance": "python client test",
    }
    with pytest.raises(ApiError) as err:
        Client(server.base).upload(metadata, weights)
    assert err.value.status == 401
    operator = Client(server.base, token=server.operator_token)
    stored = operator.upload(metadata, weights, curve="episode,reward\n0,-1.0\n1,-0.5\n")
    assert (stored.name, stored.has_curve, stored.weights is not None) == ("python_upload", True, True)
    assert operator.skill("python_upload").provenance == "python client test"
    assert operator.weights("python_upload") == weights
    # Pending until a worker qualifies it (this server runs none), with its qualify job queued.
    assert stored.admission is not None and stored.admission["state"] == "pending"
    with pytest.raises(ApiError) as err:
        operator.upload(metadata, weights)
    assert err.value.status == 409
    page = operator.jobs(limit=10)
    assert page.limit == 10 and all(isinstance(j, Job) for j in page.items)
    assert [(j.kind, j.status) for j in page.items if j.base_skill == "python_upload"] == [
        ("qualify", "queued")
    ]
    forced = operator.force("python_upload")
    assert forced.admission["state"] == "forced" and forced.admission["forced_by"]
    with pytest.raises(ApiError) as err:
        operator.force("python_upload")
    assert err.value.status == 409


def test_problems_become_api_errors_with_status_field_and_detail(server) -> None:
    client = Client(server.base)
    with pytest.raises(ApiError) as err:
        client.query(["fixed", 6], "flocking", [1, 0, 0.45])
    e = err.value
    assert e.status == 422 and e.field is not None and e.field.startswith("task") and e.detail
    with pytest.raises(ApiError) as err:
        client.skill("no_such_skill")
    assert err.value.status == 404 and "no_such_skill" in err.value.detail
    with pytest.raises(ApiError) as err:
        client.act(np.zeros((2, 27)), skills={"floc_3_fixed": 1.0})
    assert err.value.status == 422 and err.value.field == "observations[0]"
    with pytest.raises(ApiError) as err:
        client.act(np.zeros((2, 28)), skills={"floc_3_fixed": 0.6, "floc_5_fixed": 0.6})
    assert err.value.status == 422 and err.value.field is not None
    with pytest.raises(ApiError) as err:
        client.skills(limit=100000)
    assert err.value.status in (400, 422)


# --- against a stub ----------------------------------------------------------------------------

PAGE = json.dumps({"items": [], "total": 0, "limit": 50, "offset": 0}).encode()


class Stub:
    """Answers `GET /v1/skills` from a script of `(status, headers, delay_s)` then 200s."""

    def __init__(self, script: list[tuple[int, dict[str, str], float]]) -> None:
        self.script = list(script)
        self.requests: list[float] = []
        stub = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 - http.server's name
                stub.requests.append(time.monotonic())
                status, headers, delay = stub.script.pop(0) if stub.script else (200, {}, 0.0)
                time.sleep(delay)
                body = PAGE if status == 200 else json.dumps({
                    "type": "urn:skillgraph:problem:unavailable", "title": "Service Unavailable",
                    "status": status, "detail": "busy", "field": None,
                }).encode()
                self.send_response(status)
                self.send_header("content-type",
                                 "application/json" if status == 200 else "application/problem+json")
                for k, v in headers.items():
                    self.send_header(k, v)
                self.send_header("content-length", str(len(body)))
                self.end_headers()
                try:
                    self.wfile.write(body)
                except BrokenPipeError:
                    pass

            def log_message(self, *args: object) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.base = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()


@pytest.fixture
def stub() -> Iterator[type[Stub]]:
    made: list[Stub] = []

    def make(script):
        s = Stub(script)
        made.append(s)
        return s

    yield make  # type: ignore[misc]
    for s in made:
        s.httpd.shutdown()


def test_retries_on_503_honouring_retry_after(stub) -> None:
    s = stub([(503, {"retry-after": "0"}, 0.0), (503, {"retry-after": "1"}, 0.0)])
    page = Client(s.base, retries=3, backoff=5.0).skills()
    assert page.total == 0 and len(s.requests) == 3
    gaps = np.diff(s.requests)
    assert gaps[0] < 1.0  # Retry-After 0, not the 5 s backoff
    assert 1.0 <= gaps[1] < 2.5


def test_retries_on_429_with_backoff_then_gives_up(stub) -> None:
    s = stub([(429, {}, 0.0)] * 5)
    started = time.monotonic()
    with pytest.raises(ApiError) as err:
        Client(s.base, retries=2, backoff=0.1).skills()
    assert err.value.status == 429 and err.value.detail == "busy"
    assert len(s.requests) == 3 and time.monotonic() - started >= 0.3  # 0.1 + 0.2
    s2 = stub([(500, {}, 0.0)])
    with pytest.raises(ApiError) as err:
        Client(s2.base, retries=3).skills()
    assert err.value.status == 500 and len(s2.requests) == 1  # not retried


def test_timeouts_raise_api_error(stub) -> None:
    s = stub([(200, {}, 2.0)])
    with pytest.raises(ApiError) as err:
        Client(s.base, timeout=0.3).skills()
    assert err.value.status == 0 and "timed out" in str(err.value)


# --- drift against openapi.yaml ----------------------------------------------------------------


def test_the_client_matches_openapi_yaml() -> None:
    spec = yaml.safe_load((ROOT / "openapi.yaml").read_text())
    schemas = spec["components"]["schemas"]
    for route, (method, path) in ROUTES.items():
        assert path in spec["paths"], f"{route}: {path} is not in openapi.yaml"
        op = spec["paths"][path].get(method.lower())
        assert op is not None, f"{route}: {method} {path} is not in openapi.yaml"
        declared = {p["name"]: p["in"] for p in op.get("parameters", [])}
        for name in [part[1:-1] for part in path.split("/") if part.startswith("{")]:
            assert declared.get(name) == "path", f"{route}: path parameter {name}"
        for name in QUERY_PARAMETERS.get(route, ()):
            assert declared.get(name) == "query", f"{route}: query parameter {name} not declared"

    def props(name: str) -> set[str]:
        return set(schemas[name]["properties"])

    assert set(Client._query_body(["fixed", 6], "flocking", [1, 0, 0.4, 3], dict(
        alpha_high=0.9, alpha_low=0.8, max_blend=2, span_guard=True, top_k=5))) <= props("QueryRequest")
    assert {"observations", "decision", "query"} <= props("ActRequest")
    assert props("ActDecision") == {"skills"} and {"skill", "weight"} <= props("MemberView")
    assert {"metadata", "weights", "curve"} <= props("SkillUploadForm")
    assert set(SkillInfo.__dataclass_fields__) <= props("SkillView")
    assert set(Job.__dataclass_fields__) - {"extra"} <= props("JobView")
    assert set(RankedSkill.__dataclass_fields__) <= props("RankedSkillView")
    assert set(Decision.__dataclass_fields__) <= props("DecisionView")
    assert set(QueryResult.__dataclass_fields__) <= props("QueryResponse")
    assert {"actions", "skills", "obs_dim", "act_dim", "query"} <= props("ActResponse")
    assert {"status", "field", "detail", "title", "type"} <= props("Problem")
    for page in ("SkillPage", "JobPage"):
        assert {"items", "total", "limit", "offset"} <= props(page)
