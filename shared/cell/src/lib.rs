//! # hrc-cell
//!
//! The cell's logic, with no I/O: what the intent and planner services run, and what the simulated
//! study steps, so that a rule is written once. No zenoh in its tree: the services add their loop
//! and `main`, the simulator its people and its arm.
//!
//! | module | what it holds |
//! |---|---|
//! | [`intent`] | [`Intent`]: a goal predictor per person, the goal set, bounded histories |
//! | [`planner`] | [`Planner`]: the policy and the stamping task, the inputs, the safe hold |
//! | this file | [`Goals`]: the scene's goals by bus id, and the one mapping of the task's events to the wire |

pub mod intent;
pub mod planner;

pub use intent::Intent;
pub use planner::{Planner, PlannerConfig};

use hrc_core::policy::PolicyKind;
use hrc_core::task::TaskEvent as TaskStep;
use hrc_msgs::msg::{GoalSet, TaskEvent};
use hrc_msgs::{GoalId, GoalIds, IdError};
use hrc_scene::Scene;

/// A scene's goals as a goal set, nothing done yet.
pub fn goal_set(scene: &Scene) -> Result<GoalSet, IdError> {
    GoalSet::fresh(scene.goals.iter().map(|g| (g.name.as_str(), g.position)))
}

/// Intent for `scene`: its predictor, its completion detector and its precedence, its goals set.
/// What the intent service and `hrc run` start with, and what the study steps. `history_seconds`
/// of beliefs are kept for queries (0 keeps none).
pub fn intent(scene: &Scene, history_seconds: f64) -> Result<Intent, CellError> {
    let goals = goal_set(scene)?;
    let ids = goals.goals.iter().map(|g| g.id.clone()).collect();
    let mut intent = Intent::new(scene.predictor.clone(), history_seconds)
        .with_completion(scene.completion.clone())
        .with_precedence(ids, scene.precedence());
    intent.set_goals(&goals)?;
    Ok(intent)
}

/// The planner for `scene` running `algorithm`, timed as the scene's `[robot.planner]` says:
/// what `hrc run` starts and what the study steps.
pub fn planner(scene: &Scene, algorithm: PolicyKind, seed: u64) -> Result<Planner, IdError> {
    Planner::new(scene, PlannerConfig::of(scene, algorithm, seed))
}

#[derive(Debug, thiserror::Error)]
pub enum CellError {
    #[error("a goal's name is not a bus id")]
    GoalId(#[from] IdError),
    #[error("the scene's goals: {0}")]
    Predictor(#[from] hrc_core::predict::PredictError),
}

/// The scene's goals by bus id, in scene order: the one place a goal's index (the task's and the
/// predictor's) becomes its id on the wire, and back.
#[derive(Clone, Debug, PartialEq)]
pub struct Goals {
    ids: GoalIds,
}

impl Goals {
    pub fn of(scene: &Scene) -> Result<Self, IdError> {
        Ok(Self {
            ids: GoalIds::new(scene.goals.iter().map(|g| g.name.as_str()))?,
        })
    }

    pub fn ids(&self) -> &[GoalId] {
        self.ids.ids()
    }

    pub fn id(&self, goal: usize) -> &GoalId {
        self.ids.id(goal)
    }

    /// The index of `goal`, if the scene has it.
    pub fn index(&self, goal: &GoalId) -> Option<usize> {
        self.ids.index(goal)
    }

    /// The stamping task's event as it goes on the wire.
    pub fn to_wire(&self, step: TaskStep) -> TaskEvent {
        match step {
            TaskStep::Committed { goal } => TaskEvent::Committed {
                goal: self.id(goal).clone(),
            },
            TaskStep::StampStarted { goal } => TaskEvent::StampStarted {
                goal: self.id(goal).clone(),
            },
            TaskStep::Stamped { goal } => TaskEvent::Stamped {
                goal: self.id(goal).clone(),
            },
            TaskStep::RobotDone => TaskEvent::RobotDone,
            TaskStep::Abandoned { goal } => TaskEvent::Abandoned {
                goal: self.id(goal).clone(),
            },
        }
    }

    /// A wire event as the stamping task's, if it is one of the task's and names a goal of the
    /// scene (a person's tie, the trial's start and end are not the task's).
    pub fn from_wire(&self, event: &TaskEvent) -> Option<TaskStep> {
        let goal = |g: &GoalId| self.index(g);
        Some(match event {
            TaskEvent::Committed { goal: g } => TaskStep::Committed { goal: goal(g)? },
            TaskEvent::StampStarted { goal: g } => TaskStep::StampStarted { goal: goal(g)? },
            TaskEvent::Stamped { goal: g } => TaskStep::Stamped { goal: goal(g)? },
            TaskEvent::RobotDone => TaskStep::RobotDone,
            TaskEvent::Abandoned { goal: g } => TaskStep::Abandoned { goal: goal(g)? },
            TaskEvent::TrialStarted { .. }
            | TaskEvent::Tied { .. }
            | TaskEvent::TrialEnded { .. } => {
                return None;
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_task_event_goes_to_the_wire_and_back() {
        let goals = Goals::of(&Scene::default()).unwrap();
        let steps = [
            TaskStep::Committed { goal: 0 },
            TaskStep::StampStarted { goal: 1 },
            TaskStep::Stamped { goal: 2 },
            TaskStep::RobotDone,
            TaskStep::Abandoned { goal: 3 },
        ];
        for step in steps {
            assert_eq!(goals.from_wire(&goals.to_wire(step)), Some(step));
        }
        let unknown = TaskEvent::Stamped {
            goal: "box9".parse().unwrap(),
        };
        assert_eq!(goals.from_wire(&unknown), None);
    }
}
