//! The service as the scenario sees it: [`skillgraph_wire::Client`] driven from synchronous code
//! by a small runtime of its own, with each decided skill's actor downloaded once.

use std::collections::HashMap;
use std::time::Duration;

use anyhow::{anyhow, Context};
use reqwest::StatusCode;
use skillgraph_marl::policy::Policy;
use skillgraph_wire::query::{QueryRequest, QueryResponse};
use skillgraph_wire::{Client, ClientError};

/// How long one request may take.
const TIMEOUT: Duration = Duration::from_secs(60);

pub struct ServiceClient {
    client: Client,
    runtime: tokio::runtime::Runtime,
    policies: HashMap<String, Policy>,
}

impl ServiceClient {
    /// A client of the service at `server` (base URL), with an optional bearer token.
    pub fn new(server: &str, token: Option<String>) -> anyhow::Result<Self> {
        let http = reqwest::Client::builder()
            .timeout(TIMEOUT)
            .build()
            .context("building the HTTP client")?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .context("starting the HTTP client's runtime")?;
        Ok(Self {
            client: Client::new(http, server, token),
            runtime,
            policies: HashMap::new(),
        })
    }

    fn unreachable(&self, e: ClientError) -> anyhow::Error {
        anyhow::Error::new(e).context(format!(
            "cannot reach the service at {}",
            self.client.base()
        ))
    }

    /// `POST /v1/query`.
    pub fn query(&self, query: &QueryRequest) -> anyhow::Result<QueryResponse> {
        let url = format!("{}/v1/query", self.client.base());
        match self.runtime.block_on(self.client.query(query)) {
            Ok(answer) => Ok(answer),
            Err(e @ ClientError::Status { status, .. }) => Err(anyhow!(
                "POST {url} {}: {status} {}",
                serde_json::to_string(query).expect("a query serialises"),
                e.detail().unwrap_or_default()
            )),
            Err(e) => Err(self.unreachable(e)),
        }
    }

    /// Downloads and parses `skill`'s actor unless it is cached.
    pub fn load(&mut self, skill: &str) -> anyhow::Result<()> {
        if self.policies.contains_key(skill) {
            return Ok(());
        }
        let bytes = match self.runtime.block_on(self.client.skill_weights(skill)) {
            Ok(bytes) => bytes,
            Err(e) if e.status() == Some(StatusCode::NOT_FOUND) => {
                return Err(anyhow!(
                    "the decided skill `{skill}` has no weights on the service: {}",
                    e.detail().unwrap_or_default()
                ))
            }
            Err(e @ ClientError::Status { status, .. }) => {
                return Err(anyhow!(
                    "downloading the weights of skill `{skill}`: {status} {}",
                    e.detail().unwrap_or_default()
                ))
            }
            Err(e) => return Err(self.unreachable(e)),
        };
        let policy = Policy::from_safetensors(&bytes)
            .with_context(|| format!("reading the weights of skill `{skill}`"))?;
        self.policies.insert(skill.to_string(), policy);
        Ok(())
    }

    /// A loaded actor ([`ServiceClient::load`] first; panics otherwise).
    pub fn policy(&self, skill: &str) -> &Policy {
        &self.policies[skill]
    }
}
