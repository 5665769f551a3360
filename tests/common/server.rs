//! Starts the real `ferrogym serve` binary on 127.0.0.1:0 and connects to it.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

use ferrogym::proto::v1 as pb;
use ferrogym::proto::v1::ferro_gym_client::FerroGymClient;
use tonic::transport::Channel;

pub struct ServerProcess {
    pub child: Child,
    pub addr: String,
}

impl ServerProcess {
    pub fn start(extra: &[&str]) -> ServerProcess {
        Self::start_with_env(extra, &[])
    }

    /// Starts the server with extra environment variables.
    pub fn start_with_env(extra: &[&str], env: &[(&str, &str)]) -> ServerProcess {
        Self::start_under(&[], extra, env)
    }

    /// Starts the server through a command that runs it (`prefix` then the binary), e.g.
    /// `["prlimit", "--as=4294967296", "--"]` to serve under an address-space limit.
    pub fn start_under(prefix: &[&str], extra: &[&str], env: &[(&str, &str)]) -> ServerProcess {
        let bin = env!("CARGO_BIN_EXE_ferrogym");
        let mut command = match prefix.split_first() {
            Some((first, rest)) => {
                let mut c = Command::new(first);
                c.args(rest).arg(bin);
                c
            }
            None => Command::new(bin),
        };
        let mut child = command
            .args(["serve", "--addr", "127.0.0.1:0"])
            .args(extra)
            .env_remove("FERROGYM_TOKEN")
            .envs(env.iter().copied())
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start ferrogym serve");
        let stdout = child.stdout.take().unwrap();
        let mut line = String::new();
        BufReader::new(stdout).read_line(&mut line).expect("read the listening line");
        let addr = line
            .trim()
            .strip_prefix("ferrogym listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .to_string();
        ServerProcess { child, addr }
    }

    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    pub async fn client(&self) -> FerroGymClient<Channel> {
        FerroGymClient::connect(self.url()).await.expect("connect")
    }

    /// Sends SIGTERM and waits; returns the exit code.
    pub fn terminate(&mut self) -> Option<i32> {
        let _ = Command::new("kill").args(["-TERM", &self.child.id().to_string()]).status();
        self.child.wait().ok().and_then(|s| s.code())
    }
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn f32_tensor(shape: Vec<u32>, data: &[f32]) -> pb::Tensor {
    ferrogym::server::tensor(shape, data)
}

pub fn decode_f32(t: &Option<pb::Tensor>) -> Vec<f32> {
    t.as_ref().unwrap().data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

pub async fn create(
    c: &mut FerroGymClient<Channel>,
    env: &str,
    n: u32,
    config: &str,
    autoreset: pb::AutoresetMode,
) -> Result<pb::CreateSessionResponse, tonic::Status> {
    c.create_session(pb::CreateSessionRequest {
        env_id: env.into(),
        num_envs: n,
        seed: None,
        config_json: config.into(),
        autoreset: autoreset as i32,
        threads: 0,
    })
    .await
    .map(|r| r.into_inner())
}

pub async fn reset(
    c: &mut FerroGymClient<Channel>,
    id: &str,
    seed: Option<u64>,
) -> Result<pb::StepResult, tonic::Status> {
    c.reset(pb::ResetRequest { session_id: id.into(), env_ids: vec![], seed, seeds: vec![] })
        .await
        .map(|r| r.into_inner().result.unwrap())
}

pub async fn step(
    c: &mut FerroGymClient<Channel>,
    id: &str,
    rows: u32,
    a: u32,
    actions: &[f32],
) -> Result<pb::StepResult, tonic::Status> {
    c.step(pb::StepRequest {
        session_id: id.into(),
        actions: Some(f32_tensor(vec![rows, a], actions)),
        env_ids: vec![],
        batch_size: None,
    })
    .await
    .map(|r| r.into_inner().result.unwrap())
}
