"""A client for the skill-graph HTTP service (``openapi.yaml``): typed results, numpy in and out
for actions, every failure raised as :class:`ApiError` (with the problem+json ``status``,
``field`` and ``detail``), retries with exponential backoff on 429 and 503 that honour
``Retry-After``, and a timeout on every request. Standard library only (``urllib``)."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

from .features import Features, parse_text

#: The routes the client calls, as ``(method, path template)`` (checked against ``openapi.yaml``
#: by the test suite).
ROUTES = {
    "query": ("POST", "/v1/query"),
    "act": ("POST", "/v1/act"),
    "skills": ("GET", "/v1/skills"),
    "skill": ("GET", "/v1/skills/{name}"),
    "weights": ("GET", "/v1/skills/{name}/weights"),
    "upload": ("POST", "/v1/skills"),
    "force": ("POST", "/v1/skills/{name}/force"),
    "jobs": ("GET", "/v1/jobs"),
    "job": ("GET", "/v1/jobs/{id}"),
}
#: The query parameters each GET route may be sent.
QUERY_PARAMETERS = {
    "skills": ("status", "family", "environment", "task", "has_weights", "limit", "offset"),
    "jobs": ("status", "limit", "offset"),
}
RETRY_STATUSES = (429, 503)


class ApiError(Exception):
    """A failed request: the service's problem+json (``status``, ``field``, ``detail``, ``title``,
    ``type``), or ``status`` 0 when no response came (connection refused, timeout)."""

    def __init__(
        self,
        status: int,
        detail: str,
        field: Optional[str] = None,
        title: str = "",
        type: str = "",
    ) -> None:
        where = f" ({field})" if field else ""
        super().__init__(f"{status} {title}{where}: {detail}" if status else detail)
        self.status = status
        self.detail = detail
        self.field = field
        self.title = title
        self.type = type


@dataclass(frozen=True)
class Member:
    skill: str
    weight: float


@dataclass(frozen=True)
class RankedSkill:
    skill: str
    score: float
    env_score: float
    task_score: float


@dataclass(frozen=True)
class Decision:
    kind: str
    """``select``, ``blend`` or ``refine``."""
    skills: list[Member]
    base: str
    reason: str
    excluded: list[dict[str, Any]]


@dataclass(frozen=True)
class JobRef:
    id: int
    status: str
    href: str
    result_skill: Optional[str]


@dataclass(frozen=True)
class QueryResult:
    model_version: str
    decision: Decision
    ranking: list[RankedSkill]
    job: Optional[JobRef]
    job_note: Optional[str]

    @classmethod
    def parse(cls, body: Mapping[str, Any]) -> "QueryResult":
        d = body["decision"]
        job = body.get("job")
        return cls(
            model_version=body["model_version"],
            decision=Decision(
                kind=d["kind"],
                skills=[Member(m["skill"], float(m["weight"])) for m in d["skills"]],
                base=d["base"],
                reason=d["reason"],
                excluded=list(d.get("excluded", [])),
            ),
            ranking=[
                RankedSkill(r["skill"], r["score"], r["env_score"], r["task_score"])
                for r in body["ranking"]
            ],
            job=JobRef(job["id"], job["status"], job["href"], job.get("result_skill"))
            if job
            else None,
            job_note=body.get("job_note"),
        )


@dataclass(frozen=True)
class ActResult:
    actions: npt.NDArray[np.float64]
    """Shaped as the observations, with ``act_dim`` in place of ``obs_dim``."""
    skills: list[Member]
    obs_dim: int
    act_dim: int
    query: Optional[QueryResult]


@dataclass(frozen=True)
class SkillInfo:
    name: str
    family: str
    environment: str
    task: str
    obs_dim: int
    act_dim: int
    status: str
    has_curve: bool
    created_at: str
    weights: Optional[dict[str, Any]] = None
    metrics: Optional[dict[str, Any]] = None
    provenance: Optional[str] = None
    retired_at: Optional[str] = None
    admission: Optional[dict[str, Any]] = None
    """``state`` (``pending``, ``admitted`` or ``forced``), the worker's ``qualification`` and
    ``forced_by``: an uploaded skill is answered only once admitted or forced."""

    @classmethod
    def parse(cls, body: Mapping[str, Any]) -> "SkillInfo":
        names = cls.__dataclass_fields__
        return cls(**{k: v for k, v in body.items() if k in names})


@dataclass(frozen=True)
class Page:
    items: list[Any]
    total: int
    limit: int
    offset: int


@dataclass(frozen=True)
class Job:
    id: int
    status: str
    base_skill: str
    family: str
    environment: list[float]
    task: list[float]
    episodes: int
    attempts: int
    created_at: str
    updated_at: str
    kind: str = "refine"
    """``refine`` (fine-tune ``base_skill`` for the target) or ``qualify`` (evaluate an upload)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """The optional fields (``error``, ``progress``, ``result_skill``, lease)."""

    @classmethod
    def parse(cls, body: Mapping[str, Any]) -> "Job":
        names = [n for n in cls.__dataclass_fields__ if n != "extra"]
        return cls(
            **{n: body[n] for n in names if n in body},
            extra={k: v for k, v in body.items() if k not in names},
        )


Skills = Union[Decision, Sequence[Member], Sequence[tuple[str, float]], Mapping[str, float]]


def _members(skills: Skills) -> list[dict[str, Any]]:
    if isinstance(skills, Decision):
        skills = skills.skills
    if isinstance(skills, Mapping):
        return [{"skill": k, "weight": float(w)} for k, w in skills.items()]
    out = []
    for m in skills:
        name, weight = (m.skill, m.weight) if isinstance(m, Member) else m
        out.append({"skill": name, "weight": float(weight)})
    return out


def _features(value: Features) -> Any:
    """The JSON form of features: a list, or an object by name."""
    if isinstance(value, str):
        value = parse_text(value)
    return dict(value) if isinstance(value, Mapping) else list(value)


class Client:
    """``Client("http://127.0.0.1:8080", token=None)``. ``retries`` extra tries on 429/503, the
    n-th after ``Retry-After`` seconds or ``backoff · 2ⁿ`` (at most ``max_backoff``)."""

    def __init__(
        self,
        base_url: str,
        token: Optional[str] = None,
        timeout: float = 30.0,
        retries: int = 3,
        backoff: float = 0.25,
        max_backoff: float = 30.0,
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self.token = token
        self.timeout = timeout
        self.retries = retries
        self.backoff = backoff
        self.max_backoff = max_backoff

    def _request(
        self,
        route: str,
        path_args: Optional[Mapping[str, Any]] = None,
        params: Optional[Mapping[str, Any]] = None,
        body: Optional[bytes] = None,
        content_type: Optional[str] = None,
    ) -> tuple[bytes, Mapping[str, str]]:
        method, template = ROUTES[route]
        path = template.format(
            **{k: urllib.parse.quote(str(v), safe="") for k, v in (path_args or {}).items()}
        )
        query = {
            k: (str(v).lower() if isinstance(v, bool) else v)
            for k, v in (params or {}).items()
            if v is not None
        }
        url = self.base_url + path + ("?" + urllib.parse.urlencode(query) if query else "")
        headers = {"accept": "application/json, application/problem+json, */*"}
        if self.token:
            headers["authorization"] = f"Bearer {self.token}"
        if content_type:
            headers["content-type"] = content_type
        attempt = 0
        while True:
            request = urllib.request.Request(url, data=body, method=method, headers=headers)
            try:
                with urllib.request.urlopen(request, timeout=self.timeout) as response:
                    return response.read(), dict(response.headers.items())
            except urllib.error.HTTPError as err:
                data = err.read()
                if err.code in RETRY_STATUSES and attempt < self.retries:
                    time.sleep(self._delay(attempt, err.headers.get("retry-after")))
                    attempt += 1
                    continue
                raise self._problem(err.code, data) from None
            except (urllib.error.URLError, TimeoutError, OSError) as err:
                reason = getattr(err, "reason", err)
                raise ApiError(0, f"{method} {url}: {reason}") from None

    def _delay(self, attempt: int, retry_after: Optional[str]) -> float:
        if retry_after is not None:
            try:
                return min(max(float(retry_after), 0.0), self.max_backoff)
            except ValueError:
                pass
        return min(self.backoff * 2**attempt, self.max_backoff)

    @staticmethod
    def _problem(status: int, data: bytes) -> ApiError:
        try:
            p = json.loads(data)
        except ValueError:
            p = None
        if not isinstance(p, dict):
            return ApiError(status, data.decode("utf-8", "replace").strip() or "no detail")
        return ApiError(
            int(p.get("status", status)),
            str(p.get("detail", "")),
            p.get("field"),
            str(p.get("title", "")),
            str(p.get("type", "")),
        )

    def _json(self, route: str, payload: Optional[Any] = None, **kwargs: Any) -> Any:
        body = None if payload is None else json.dumps(payload).encode()
        data, _ = self._request(
            route, body=body, content_type="application/json" if body else None, **kwargs
        )
        return json.loads(data)

    @staticmethod
    def _query_body(
        environment: Features, family: str, task: Features, options: Mapping[str, Any]
    ) -> dict[str, Any]:
        body = {"environment": _features(environment), "family": family, "task": _features(task)}
        body.update({k: v for k, v in options.items() if v is not None})
        return body

    def query(
        self, environment: Features, family: str, task: Features, **options: Any
    ) -> QueryResult:
        """Ranks the skills for an environment + task and decides (``POST /v1/query``).
        ``options``: ``alpha_high``, ``alpha_low``, ``max_blend``, ``span_guard``, ``top_k``."""
        return QueryResult.parse(
            self._json("query", self._query_body(environment, family, task, options))
        )

    def act(
        self,
        observations: npt.ArrayLike,
        skills: Optional[Skills] = None,
        query: Optional[Mapping[str, Any]] = None,
    ) -> ActResult:
        """Actions of named skills (``skills``: a decision, members or ``{name: weight}``) or of a
        query's decision (``query``: a ``POST /v1/query`` body) for observations of any shape
        ``(…, obs_dim)``; ``actions`` comes back as ``(…, act_dim)`` float64."""
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim == 0:
            raise ValueError("observations: expected an array of rows")
        rows = obs.reshape(-1, obs.shape[-1])
        payload: dict[str, Any] = {"observations": rows.tolist()}
        if skills is not None:
            payload["decision"] = {"skills": _members(skills)}
        if query is not None:
            payload["query"] = dict(query)
        body = self._json("act", payload)
        actions = np.asarray(body["actions"], dtype=np.float64).reshape(
            *obs.shape[:-1], body["act_dim"]
        )
        return ActResult(
            actions=actions,
            skills=[Member(m["skill"], float(m["weight"])) for m in body["skills"]],
            obs_dim=body["obs_dim"],
            act_dim=body["act_dim"],
            query=QueryResult.parse(body["query"]) if body.get("query") else None,
        )

    def skills(
        self,
        status: Optional[str] = None,
        family: Optional[str] = None,
        environment: Optional[str] = None,
        task: Optional[str] = None,
        has_weights: Optional[bool] = None,
        limit: Optional[int] = None,
        offset: Optional[int] = None,
    ) -> Page:
        """One page of skills (``GET /v1/skills``); ``items`` are :class:`SkillInfo`."""
        params = dict(
            status=status,
            family=family,
            environment=environment,
            task=task,
            has_weights=has_weights,
            limit=limit,
            offset=offset,
        )
        body = self._json("skills", params=params)
        return Page([SkillInfo.parse(s) for s in body["items"]], body["total"], body["limit"], body["offset"])

    def skill(self, name: str) -> SkillInfo:
        return SkillInfo.parse(self._json("skill", path_args={"name": name}))

    def weights(self, name: str) -> bytes:
        """The skill's safetensors bytes (``skills.Skill.from_bytes`` loads them)."""
        data, _ = self._request("weights", path_args={"name": name})
        return data

    def upload(
        self,
        metadata: Mapping[str, Any],
        weights: bytes,
        curve: Optional[str] = None,
    ) -> SkillInfo:
        """Adds a skill (``POST /v1/skills``, an operator token): ``metadata`` as the service's
        ``SkillMetadata`` JSON, ``weights`` a safetensors file, ``curve`` an optional CSV."""
        boundary = uuid.uuid4().hex
        parts = [("metadata", "application/json", json.dumps(metadata).encode(), None)]
        parts.append(("weights", "application/octet-stream", weights, "weights.safetensors"))
        if curve is not None:
            parts.append(("curve", "text/csv", curve.encode(), "curve.csv"))
        chunks = []
        for name, ctype, data, filename in parts:
            disposition = f'form-data; name="{name}"' + (f'; filename="{filename}"' if filename else "")
            chunks.append(
                f"--{boundary}\r\ncontent-disposition: {disposition}\r\n"
                f"content-type: {ctype}\r\n\r\n".encode()
                + data
                + b"\r\n"
            )
        body = b"".join(chunks) + f"--{boundary}--\r\n".encode()
        data, _ = self._request(
            "upload", body=body, content_type=f"multipart/form-data; boundary={boundary}"
        )
        return SkillInfo.parse(json.loads(data))

    def force(self, name: str) -> SkillInfo:
        """Admits a pending skill without its qualification (``POST /v1/skills/{name}/force``, an
        operator token); the service logs it and shows it as ``admission["forced_by"]``."""
        data, _ = self._request("force", path_args={"name": name})
        return SkillInfo.parse(json.loads(data))

    def jobs(
        self, status: Optional[str] = None, limit: Optional[int] = None, offset: Optional[int] = None
    ) -> Page:
        """One page of jobs (refine and qualify), newest first (``GET /v1/jobs``); ``items`` are :class:`Job`."""
        body = self._json("jobs", params=dict(status=status, limit=limit, offset=offset))
        return Page([Job.parse(j) for j in body["items"]], body["total"], body["limit"], body["offset"])

    def job(self, id: int) -> Job:
        return Job.parse(self._json("job", path_args={"id": id}))
