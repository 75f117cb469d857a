//! `hrc estop`: engage an arm's e-stop (latched), or, as the operator, reset it; `hrc resume`: the
//! operator's go-ahead after a reset or a driver start; `hrc cell clear`: the operator's word that a
//! person the arm's monitor lost is not at the cell. Each waits for the arm's state to confirm.
//!
//! ISO 13850's order: an engage stops the arm and latches; a reset releases the latch but moves
//! nothing (the arm holds and refuses every command); only a resume lets the planner move it again.
//! Engaging is open to many roles (`hrc/{cell}/robot/{arm}/estop`); the reset and the resume go on
//! the operator's key (`hrc/{cell}/robot/{arm}/operator`), which the router lets only the operator
//! put on.

use hrc_msgs::msg::{ArmMode, ESTOP_REASON_MAX, EStopAction, EStopMsg, Fault, RobotState};
use hrc_msgs::{ArmId, HumanId, Keys};
use hrc_node::wire::{Publisher, Qos, decode};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Reset a latched e-stop instead of engaging one (the operator's): the arm then holds until
    /// `hrc resume`.
    #[arg(long)]
    reset: bool,
    /// Why (shown in the arm's state and logs); past 200 bytes it is cut, at a character.
    #[arg(long, default_value = "hrc estop")]
    reason: String,
    #[command(flatten)]
    target: Target,
}

#[derive(clap::Args, Debug)]
pub struct ClearArgs {
    /// The person to let go (`h7`); without it, everyone the monitor has lost. Only once you have
    /// seen that nobody is within the arm's reach.
    human: Option<HumanId>,
    #[command(flatten)]
    target: Target,
}

#[derive(clap::Args, Debug)]
pub struct ResumeArgs {
    /// Who and why (shown in the driver's log).
    #[arg(long, default_value = "hrc resume")]
    reason: String,
    #[command(flatten)]
    target: Target,
}

#[derive(clap::Args, Debug)]
pub struct Target {
    #[arg(long, default_value = "wam")]
    arm: ArmId,
    #[command(flatten)]
    bus: super::ClientArgs,
    /// How long to wait for the arm to confirm, ms.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let action = if args.reset {
        EStopAction::Reset
    } else {
        EStopAction::Engage
    };
    super::runtime()?.block_on(send(&args.target, action, args.reason))
}

pub fn run_resume(args: ResumeArgs) -> anyhow::Result<()> {
    super::runtime()?.block_on(send(&args.target, EStopAction::Resume, args.reason))
}

pub fn run_clear(args: ClearArgs) -> anyhow::Result<()> {
    let who = args.human.map(|h| h.to_string()).unwrap_or_default();
    super::runtime()?.block_on(send(&args.target, EStopAction::Clear, who))
}

/// Whether an arm in `mode` shows `action` done.
pub fn shown_by(action: EStopAction, mode: ArmMode) -> bool {
    match action {
        EStopAction::Engage => mode == ArmMode::EStop,
        EStopAction::Reset => mode != ArmMode::EStop,
        EStopAction::Resume => !matches!(mode, ArmMode::EStop | ArmMode::AwaitingResume),
        EStopAction::Clear => true,
    }
}

/// Whether `state` shows `action` done: its mode, and for a resume no fault that still waits
/// (an arm stopping after the resume is not yet in `Holding`).
pub fn confirms(action: EStopAction, state: &RobotState) -> bool {
    let waiting = matches!(state.fault, Some(Fault::AwaitingResume { .. }));
    shown_by(action, state.mode) && !(action == EStopAction::Resume && waiting)
}

/// Whether `state` shows the clearing of `who` (empty: everyone lost) done.
fn cleared(who: &str, state: &RobotState) -> bool {
    match &state.fault {
        Some(Fault::PersonLost { people, overflow }) => {
            !who.is_empty() && !*overflow && people.iter().all(|p| p.human.as_str() != who)
        }
        _ => true,
    }
}

/// The key `action` goes on.
pub fn key_of(keys: &Keys, arm: &ArmId, action: EStopAction) -> String {
    match action {
        EStopAction::Engage => keys.estop(arm),
        EStopAction::Reset | EStopAction::Resume | EStopAction::Clear => keys.operator(arm),
    }
}

async fn send(target: &Target, action: EStopAction, reason: String) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("warn");
    let session = super::bus_client(&target.bus, Some(target.timeout_ms)).await?;
    let keys = Keys::new(&target.bus.cell);
    let arm = &target.arm;
    let states = session
        .declare_subscriber(keys.robot_state(arm))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let key = key_of(&keys, arm, action);
    let mut publisher: Publisher<EStopMsg> =
        Publisher::declare(&session, key.clone(), Qos::Safety).await?;
    if reason.len() > ESTOP_REASON_MAX {
        eprintln!(
            "hrc: the reason is {} bytes; it goes cut to {ESTOP_REASON_MAX}",
            reason.len()
        );
    }
    let msg = EStopMsg::new(action, &reason);
    // A clear is confirmed only by a state the driver sent after it: one from before says nothing.
    let before = match action {
        EStopAction::Clear => {
            let first = tokio::time::timeout(
                Duration::from_millis(target.timeout_ms),
                states.recv_async(),
            )
            .await;
            first
                .ok()
                .and_then(|s| s.ok())
                .and_then(|s| decode::<RobotState>(&s).ok())
                .map(|e| e.stamp)
        }
        _ => None,
    };
    let sent = Instant::now();
    publisher.put(hrc_node::clock::unix_now(), msg).await?;
    let limit = Duration::from_millis(target.timeout_ms);
    let confirmed = tokio::time::timeout(limit, async {
        while let Ok(sample) = states.recv_async().await {
            let Ok(env) = decode::<RobotState>(&sample) else {
                continue;
            };
            let done = match action {
                EStopAction::Clear => {
                    before.is_none_or(|b| env.stamp > b) && cleared(&reason, &env.body)
                }
                _ => confirms(action, &env.body),
            };
            if done {
                return Some(env.body);
            }
        }
        None
    })
    .await
    .ok()
    .flatten();
    let _ = session.close().await;
    let done = match action {
        EStopAction::Engage => "E-STOP ENGAGED",
        EStopAction::Reset => "e-stop reset; the arm holds until `hrc resume`",
        EStopAction::Resume => "resumed",
        EStopAction::Clear => "cleared: the monitor no longer holds for them",
    };
    match confirmed {
        Some(st) => {
            println!(
                "{arm}: {done} (confirmed by the arm's state in {:.0} ms: mode {:?}{})",
                sent.elapsed().as_secs_f64() * 1e3,
                st.mode,
                st.fault.map(|f| format!(", {f}")).unwrap_or_default()
            );
            Ok(())
        }
        None => anyhow::bail!(
            "sent, but the arm {arm} did not confirm within {} ms: is its driver running, may this client put on {key}{}",
            target.timeout_ms,
            match action {
                EStopAction::Engage => "?",
                EStopAction::Reset => " (the operator only), and is the e-stop engaged?",
                EStopAction::Resume =>
                    " (the operator only), and was the e-stop reset first (`hrc estop --reset`)?",
                EStopAction::Clear =>
                    " (the operator only), and does the monitor track that person?",
            }
        ),
    }
}
