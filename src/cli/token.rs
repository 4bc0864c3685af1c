//! `skillgraph token …`: API tokens in the service database (the server may be running).

use clap::{Args, Subcommand, ValueEnum};

use super::serve::ConfigArgs;
use crate::service::auth::create_token;
use crate::store::tokens::{self as token_rows, Role};
use crate::store::Store;

#[derive(Debug, Subcommand)]
pub enum TokenCommand {
    /// Creates a token and prints it once (only its SHA-256 is stored).
    Create(CreateArgs),
    /// Lists the stored tokens: id, role, name, created, revoked (never the secrets).
    List(ListArgs),
    /// Revokes a token by id: the server refuses it from its next request on.
    Revoke(RevokeArgs),
}

#[derive(Debug, Args)]
pub struct ListArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
}

#[derive(Debug, Args)]
pub struct RevokeArgs {
    /// The token's id (see `token list`).
    pub id: i64,
    #[command(flatten)]
    pub config: ConfigArgs,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum RoleArg {
    /// Robot teams: read and query.
    Query,
    /// Library and graph changes.
    Operator,
    /// Refine workers.
    Worker,
}

#[derive(Debug, Args)]
pub struct CreateArgs {
    #[arg(long, value_enum)]
    pub role: RoleArg,
    /// A name to recognise the token by.
    #[arg(long, default_value = "cli")]
    pub name: String,
    #[command(flatten)]
    pub config: ConfigArgs,
}

/// Runs `f` on the service database of `config`.
fn with_store<T>(
    config: &ConfigArgs,
    f: impl AsyncFnOnce(&Store) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let config = config.load(Vec::new())?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        std::fs::create_dir_all(&config.data_dir)?;
        let store = Store::open_at(&config.database().map_err(anyhow::Error::msg)?).await?;
        let out = f(&store).await;
        store.close().await;
        out
    })
}

pub fn run(command: TokenCommand) -> anyhow::Result<()> {
    match command {
        TokenCommand::Create(args) => {
            let role = match args.role {
                RoleArg::Query => Role::Query,
                RoleArg::Operator => Role::Operator,
                RoleArg::Worker => Role::Worker,
            };
            let token = with_store(&args.config, async |store| {
                Ok(create_token(store, role, &args.name).await?)
            })?;
            println!("{token}");
            Ok(())
        }
        TokenCommand::List(args) => {
            let tokens = with_store(&args.config, async |store| {
                Ok(token_rows::list(&mut *store.read().await?).await?)
            })?;
            println!("id\trole\tname\tcreated_at\trevoked_at");
            for t in tokens {
                println!(
                    "{}\t{}\t{}\t{}\t{}",
                    t.id,
                    t.role.as_str(),
                    t.name,
                    t.created_at,
                    t.revoked_at.as_deref().unwrap_or("-")
                );
            }
            Ok(())
        }
        TokenCommand::Revoke(args) => {
            let id = args.id;
            let record = with_store(&args.config, async |store| {
                let mut tx = store.begin().await?;
                let record = token_rows::revoke(&mut tx, id).await?;
                crate::store::commit(tx).await?;
                Ok(record)
            })?;
            match record {
                Some(t) => {
                    println!("revoked token {} ({}, {})", t.id, t.role.as_str(), t.name);
                    Ok(())
                }
                None => Err(super::InputError::new(format!("token {id}: no such token")).into()),
            }
        }
    }
}
