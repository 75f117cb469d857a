//! Task precedence (the paper's future work): a partial order over the tasks of the cell, each
//! task an agent's work on one goal (a person ties box *g*, the robot stamps it). "Robot stamps a
//! box only after it is tied" is `human:g → robot:g` for every `g`; "box2 only after box1" is
//! `human:box1 → human:box2`.
//!
//! A task is **available** once every task before it is done. The predictor gives no mass to a
//! goal that is not available to the person, every policy's allowed goals leave out the robot's
//! unavailable ones, and the simulated people take only available boxes. A task started before its
//! prerequisites were done is a **violation**: the study counts them (there should be none).

/// Who does a task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Agent {
    Human,
    Robot,
}

impl Agent {
    pub fn name(self) -> &'static str {
        match self {
            Agent::Human => "human",
            Agent::Robot => "robot",
        }
    }
    fn index(self) -> usize {
        match self {
            Agent::Human => 0,
            Agent::Robot => 1,
        }
    }
}

/// One task: an agent's work on a goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Task {
    pub agent: Agent,
    pub goal: usize,
}

/// The order, over `goals` goals: per task, the tasks that must be done before it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Precedence {
    goals: usize,
    before: Vec<Vec<Task>>,
}

/// A precedence with a cycle: no order of work could satisfy it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cycle(pub Task);

impl Precedence {
    /// No constraint.
    pub fn none(goals: usize) -> Self {
        Self {
            goals,
            before: vec![Vec::new(); 2 * goals],
        }
    }

    fn slot(&self, t: Task) -> usize {
        t.agent.index() * self.goals + t.goal
    }

    /// `first` must be done before `then` starts; out-of-range goals are a bug in the caller.
    pub fn add(&mut self, first: Task, then: Task) {
        assert!(
            first.goal < self.goals && then.goal < self.goals,
            "precedence {first:?} → {then:?} out of range"
        );
        let slot = self.slot(then);
        if !self.before[slot].contains(&first) {
            self.before[slot].push(first);
        }
    }

    /// Whether nothing is constrained.
    pub fn is_empty(&self) -> bool {
        self.before.iter().all(Vec::is_empty)
    }

    /// The tasks that must be done before `t`.
    pub fn before(&self, t: Task) -> &[Task] {
        &self.before[self.slot(t)]
    }

    /// An error naming a task on a cycle, if there is one.
    pub fn check(&self) -> Result<(), Cycle> {
        // Depth-first search: 0 unvisited, 1 on the stack, 2 done.
        let mut mark = vec![0u8; self.before.len()];
        let task = |slot: usize| Task {
            agent: if slot < self.goals {
                Agent::Human
            } else {
                Agent::Robot
            },
            goal: slot % self.goals.max(1),
        };
        for root in 0..self.before.len() {
            let mut stack = vec![(root, 0usize)];
            while let Some(&mut (slot, ref mut next)) = stack.last_mut() {
                if *next == 0 {
                    if mark[slot] == 2 {
                        stack.pop();
                        continue;
                    }
                    mark[slot] = 1;
                }
                match self.before[slot].get(*next) {
                    Some(&dep) => {
                        *next += 1;
                        let d = self.slot(dep);
                        match mark[d] {
                            1 => return Err(Cycle(task(d))),
                            0 => stack.push((d, 0)),
                            _ => {}
                        }
                    }
                    None => {
                        mark[slot] = 2;
                        stack.pop();
                    }
                }
            }
        }
        Ok(())
    }

    /// Whether every task before `t` is done (`tied[g]` for the person's, `stamped[g]` for the
    /// robot's).
    pub fn available(&self, t: Task, tied: &[bool], stamped: &[bool]) -> bool {
        self.waiting_on(t, tied, stamped).next().is_none()
    }

    /// The tasks before `t` that are not done yet, as [`Precedence::available`] reads `tied` and
    /// `stamped`.
    pub fn waiting_on<'a>(
        &'a self,
        t: Task,
        tied: &'a [bool],
        stamped: &'a [bool],
    ) -> impl Iterator<Item = Task> + 'a {
        self.before(t).iter().copied().filter(move |p| {
            let done = match p.agent {
                Agent::Human => tied.get(p.goal),
                Agent::Robot => stamped.get(p.goal),
            };
            !done.copied().unwrap_or(false)
        })
    }

    /// Per goal, whether `agent`'s task on it is available, into `out`.
    pub fn available_to(&self, agent: Agent, tied: &[bool], stamped: &[bool], out: &mut Vec<bool>) {
        out.clear();
        out.extend((0..self.goals).map(|goal| self.available(Task { agent, goal }, tied, stamped)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn h(goal: usize) -> Task {
        Task {
            agent: Agent::Human,
            goal,
        }
    }
    fn r(goal: usize) -> Task {
        Task {
            agent: Agent::Robot,
            goal,
        }
    }

    #[test]
    fn a_task_is_available_once_its_prerequisites_are_done() {
        let mut p = Precedence::none(3);
        assert!(p.is_empty());
        p.add(h(0), r(0));
        p.add(h(0), h(1));
        p.add(r(1), h(2));
        assert!(p.check().is_ok());
        let (mut tied, mut stamped) = (vec![false; 3], vec![false; 3]);
        let mut out = vec![];
        p.available_to(Agent::Robot, &tied, &stamped, &mut out);
        assert_eq!(out, [false, true, true]);
        p.available_to(Agent::Human, &tied, &stamped, &mut out);
        assert_eq!(out, [true, false, false]);
        tied[0] = true;
        stamped[1] = true;
        p.available_to(Agent::Human, &tied, &stamped, &mut out);
        assert_eq!(out, [true, true, true]);
        assert!(p.available(r(0), &tied, &stamped));
    }

    #[test]
    fn cycles_are_found() {
        let mut p = Precedence::none(2);
        p.add(h(0), r(0));
        p.add(r(0), h(1));
        p.add(h(1), h(0));
        assert!(p.check().is_err());
        let mut p = Precedence::none(2);
        p.add(h(0), h(0));
        assert_eq!(p.check(), Err(Cycle(h(0))));
    }
}
