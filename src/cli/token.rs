//! `skillgraph token …`: API tokens in the service database (the server may be running).

use clap::{Args, Subcommand, ValueEnum};

use super::serve::ConfigArgs;
use crate::service::auth::create_token;
use crate::store::tokens::Role;
use crate::store::Store;

#[derive(Debug, Subcommand)]
pub enum TokenCommand {
    /// Creates a token and prints it once (only its SHA-256 is stored).
    Create(CreateArgs),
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

pub fn run(command: TokenCommand) -> anyhow::Result<()> {
    match command {
        TokenCommand::Create(args) => {
            let config = args.config.load(Vec::new())?;
            let role = match args.role {
                RoleArg::Query => Role::Query,
                RoleArg::Operator => Role::Operator,
                RoleArg::Worker => Role::Worker,
            };
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            let token = runtime.block_on(async {
                std::fs::create_dir_all(&config.data_dir)?;
                let store = Store::open(&config.database_path()).await?;
                let token = create_token(&store, role, &args.name).await?;
                store.close().await;
                anyhow::Ok(token)
            })?;
            println!("{token}");
            Ok(())
        }
    }
}
