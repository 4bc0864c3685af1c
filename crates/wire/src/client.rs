//! A typed client of the service: each call sends the wire's request body and parses the wire's
//! answer; a non-2xx answer becomes [`ClientError::Status`] with the service's body.

use reqwest::{RequestBuilder, Response, StatusCode};
use serde::de::DeserializeOwned;

use crate::jobs::{
    ClaimRequest, ClaimResponse, CompletionResponse, CompletionResult, FailRequest,
    HeartbeatRequest, HeartbeatResponse, JobView, QualificationRequest,
};
use crate::query::{QueryRequest, QueryResponse};

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("cannot reach the service: {0}")]
    Http(#[from] reqwest::Error),
    #[error("the service answered {status} to {what}: {body}")]
    Status {
        what: String,
        status: StatusCode,
        body: String,
    },
}

impl ClientError {
    /// The `detail` of a problem+json answer, or its raw text; `None` for a transport error.
    pub fn detail(&self) -> Option<String> {
        match self {
            ClientError::Http(_) => None,
            ClientError::Status { body, .. } => Some(
                serde_json::from_str::<serde_json::Value>(body)
                    .ok()
                    .and_then(|v| v["detail"].as_str().map(str::to_string))
                    .unwrap_or_else(|| body.clone()),
            ),
        }
    }

    /// The answer's status, when the service answered.
    pub fn status(&self) -> Option<StatusCode> {
        match self {
            ClientError::Http(_) => None,
            ClientError::Status { status, .. } => Some(*status),
        }
    }
}

/// One service at `base` (e.g. `http://127.0.0.1:8080`), with an optional bearer token.
#[derive(Clone, Debug)]
pub struct Client {
    http: reqwest::Client,
    base: String,
    token: Option<String>,
}

impl Client {
    pub fn new(http: reqwest::Client, base: &str, token: Option<String>) -> Self {
        Client {
            http,
            base: base.trim_end_matches('/').to_string(),
            token,
        }
    }

    /// The service's base URL, without a trailing slash.
    pub fn base(&self) -> &str {
        &self.base
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    fn auth(&self, req: RequestBuilder) -> RequestBuilder {
        match &self.token {
            Some(t) => req.bearer_auth(t),
            None => req,
        }
    }

    async fn send(&self, what: &str, req: RequestBuilder) -> Result<Response, ClientError> {
        let r = self.auth(req).send().await?;
        if r.status().is_success() {
            return Ok(r);
        }
        Err(ClientError::Status {
            what: what.to_string(),
            status: r.status(),
            body: r.text().await.unwrap_or_default(),
        })
    }

    async fn json<T: DeserializeOwned>(
        &self,
        what: &str,
        req: RequestBuilder,
    ) -> Result<T, ClientError> {
        Ok(self.send(what, req).await?.json().await?)
    }

    /// `POST /v1/query`.
    pub async fn query(&self, query: &QueryRequest) -> Result<QueryResponse, ClientError> {
        let req = self.http.post(self.url("/v1/query")).json(query);
        self.json("the query", req).await
    }

    /// `GET` of a download path such as `/v1/skills/{name}/weights`: the raw bytes.
    pub async fn download(&self, what: &str, path: &str) -> Result<Vec<u8>, ClientError> {
        let r = self.send(what, self.http.get(self.url(path))).await?;
        Ok(r.bytes().await?.to_vec())
    }

    /// `GET /v1/skills/{name}/weights`: the skill's safetensors file.
    pub async fn skill_weights(&self, skill: &str) -> Result<Vec<u8>, ClientError> {
        let what = format!("the weights of skill `{skill}`");
        self.download(&what, &format!("/v1/skills/{skill}/weights"))
            .await
    }

    /// `POST /v1/jobs/claim`: a job and its lease, or `None` when the queue is empty.
    pub async fn claim(&self, worker: &str) -> Result<Option<ClaimResponse>, ClientError> {
        let body = ClaimRequest {
            worker: worker.to_string(),
        };
        let r = self
            .send(
                "claim",
                self.http.post(self.url("/v1/jobs/claim")).json(&body),
            )
            .await?;
        if r.status() == StatusCode::NO_CONTENT {
            return Ok(None);
        }
        Ok(Some(r.json().await?))
    }

    /// `POST /v1/jobs/{id}/heartbeat`.
    pub async fn heartbeat(
        &self,
        job: i64,
        body: &HeartbeatRequest,
    ) -> Result<HeartbeatResponse, ClientError> {
        let req = self
            .http
            .post(self.url(&format!("/v1/jobs/{job}/heartbeat")))
            .json(body);
        self.json("a heartbeat", req).await
    }

    /// `POST /v1/jobs/{id}/qualification`: a qualify job's figures.
    pub async fn qualification(
        &self,
        job: i64,
        body: &QualificationRequest,
    ) -> Result<CompletionResponse, ClientError> {
        let req = self
            .http
            .post(self.url(&format!("/v1/jobs/{job}/qualification")))
            .json(body);
        self.json("a qualification", req).await
    }

    /// `POST /v1/jobs/{id}/complete`: the result, the fine-tuned skill file and its curve.
    pub async fn complete(
        &self,
        job: i64,
        result: &CompletionResult,
        weights: &[u8],
        curve: &str,
    ) -> Result<CompletionResponse, ClientError> {
        let result = serde_json::to_string(result).expect("a completion result serialises");
        let form = reqwest::multipart::Form::new()
            .part(
                "result",
                reqwest::multipart::Part::text(result)
                    .mime_str("application/json")
                    .expect("a valid media type"),
            )
            .part(
                "weights",
                reqwest::multipart::Part::bytes(weights.to_vec())
                    .file_name("skill.safetensors")
                    .mime_str("application/octet-stream")
                    .expect("a valid media type"),
            )
            .part(
                "curve",
                reqwest::multipart::Part::text(curve.to_string())
                    .mime_str("text/csv")
                    .expect("a valid media type"),
            );
        let req = self
            .http
            .post(self.url(&format!("/v1/jobs/{job}/complete")))
            .multipart(form);
        self.json("the completion", req).await
    }

    /// `POST /v1/jobs/{id}/fail`.
    pub async fn fail(&self, job: i64, body: &FailRequest) -> Result<JobView, ClientError> {
        let req = self
            .http
            .post(self.url(&format!("/v1/jobs/{job}/fail")))
            .json(body);
        self.json("the failure report", req).await
    }
}
