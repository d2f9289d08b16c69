//! Where an iteration's time goes: each phase's wall time, and the CPU time all the process's
//! threads spent during it; their ratio is how many cores the phase kept busy (rayon's waiting
//! threads spin for a while, and count as busy). A phase that runs inside others (Adam's steps)
//! is timed where it runs, by `timed_apart`, and its time moved out of theirs.

use std::cell::Cell;
use std::time::Instant;

/// The parts of Algorithm 1's iteration, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The envs' step: the physics, the observations and the reward terms.
    Physics,
    /// The rest of the rollout: the observation normalizer, the policy's forward pass and its
    /// samples, the critic's bootstrap values, the rollout's bookkeeping.
    Acting,
    /// The skill objective's reward of every transition (the discriminators' scoring), Eq. 3.
    Rewards,
    /// GAE's returns and advantages.
    Returns,
    /// The skill objective's training (the discriminators' epochs) and PPO's epochs (losses,
    /// gradients, their clipping), side by side, but for their Adam steps.
    Updates,
    /// The optimizers' steps, the objective's and PPO's (each on its own thread: the cores busy
    /// during them count the other update's work too).
    Adam,
}

impl Phase {
    pub const ALL: [Phase; 6] = [
        Phase::Physics,
        Phase::Acting,
        Phase::Rewards,
        Phase::Returns,
        Phase::Updates,
        Phase::Adam,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Phase::Physics => "rollout: env step (physics)",
            Phase::Acting => "rollout: acting (policy, normalizer, bookkeeping)",
            Phase::Rewards => "skill rewards (objective's scoring)",
            Phase::Returns => "returns (GAE)",
            Phase::Updates => "objective training beside PPO epochs (without Adam)",
            Phase::Adam => "Adam (both optimizers)",
        }
    }
}

/// Seconds per phase, summed over what was timed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    pub wall: [f64; Phase::ALL.len()],
    pub cpu: [f64; Phase::ALL.len()],
}

impl PhaseTimes {
    pub fn wall(&self, phase: Phase) -> f64 {
        self.wall[phase as usize]
    }

    /// Cores busy on average during `phase`: its CPU time over its wall time.
    pub fn cores(&self, phase: Phase) -> f64 {
        self.cpu[phase as usize] / self.wall[phase as usize].max(1e-12)
    }

    pub fn total_wall(&self) -> f64 {
        self.wall.iter().sum()
    }

    /// Adds `other`'s times, phase by phase.
    pub fn add(&mut self, other: &PhaseTimes) {
        for j in 0..Phase::ALL.len() {
            self.wall[j] += other.wall[j];
            self.cpu[j] += other.cpu[j];
        }
    }

    /// Cores busy on average over every phase.
    pub fn total_cores(&self) -> f64 {
        self.cpu.iter().sum::<f64>() / self.total_wall().max(1e-12)
    }
}

thread_local! {
    /// The time `timed_apart` measured on this thread since the running phase started.
    static TIMED_APART: Cell<PhaseTimes> = Cell::new(PhaseTimes::default());
}

/// Runs `f`, and counts its time as `phase`'s rather than the running phase's (of the
/// `PhaseClock` on this thread; without one running, the time is dropped).
pub fn timed_apart<R>(phase: Phase, f: impl FnOnce() -> R) -> R {
    let (wall, cpu) = (Instant::now(), process_cpu_seconds());
    let result = f();
    TIMED_APART.with(|apart| {
        let mut times = apart.get();
        times.wall[phase as usize] += wall.elapsed().as_secs_f64();
        times.cpu[phase as usize] += process_cpu_seconds() - cpu;
        apart.set(times);
    });
    result
}

/// Runs `f` on this thread and returns, with its result, the time `timed_apart` measured in it
/// (for a phase run on another thread than its clock's, handed over with `add_apart`).
pub fn collect_apart<R>(f: impl FnOnce() -> R) -> (R, PhaseTimes) {
    TIMED_APART.take();
    let result = f();
    (result, TIMED_APART.take())
}

/// Counts `times`, collected on another thread, as timed apart on this one.
pub fn add_apart(times: PhaseTimes) {
    TIMED_APART.with(|apart| {
        let mut sum = apart.get();
        sum.add(&times);
        apart.set(sum);
    });
}

/// When one phase ran: from its `start` to its `stop` (the next phase's start, or the clock's
/// take), times apart inside it included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseSpan {
    pub phase: Phase,
    pub start: Instant,
    pub end: Instant,
}

impl PhaseSpan {
    pub fn seconds(&self) -> f64 {
        (self.end - self.start).as_secs_f64()
    }
}

/// Times consecutive phases: `start` ends the running one and starts the next.
#[derive(Debug, Default)]
pub struct PhaseClock {
    times: PhaseTimes,
    running: Option<(Phase, Instant, f64)>,
    spans: Vec<PhaseSpan>,
}

impl PhaseClock {
    pub fn start(&mut self, phase: Phase) {
        self.stop();
        self.running = Some((phase, Instant::now(), process_cpu_seconds()));
    }

    pub fn stop(&mut self) {
        let apart = TIMED_APART.take();
        if let Some((phase, wall, cpu)) = self.running.take() {
            let end = Instant::now();
            self.spans.push(PhaseSpan {
                phase,
                start: wall,
                end,
            });
            let i = phase as usize;
            self.times.wall[i] += (end - wall).as_secs_f64() - apart.total_wall();
            self.times.cpu[i] += process_cpu_seconds() - cpu - apart.cpu.iter().sum::<f64>();
            self.times.add(&apart);
        }
    }

    /// The times and the phases' spans (in order) since the last take; the running phase (if
    /// any) is ended.
    pub fn take(&mut self) -> (PhaseTimes, Vec<PhaseSpan>) {
        self.stop();
        (std::mem::take(&mut self.times), std::mem::take(&mut self.spans))
    }
}

/// CPU seconds (user and system) of every thread of this process so far.
pub fn process_cpu_seconds() -> f64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec it is given; the clock id is a constant.
    let read = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    if read != 0 {
        return 0.0;
    }
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_count_their_own_wall_and_cpu_time() {
        let mut clock = PhaseClock::default();
        clock.start(Phase::Physics);
        // Busy until this process has spent 30 ms of CPU, however loaded the machine is.
        let until = process_cpu_seconds() + 0.03;
        let mut x = 0u64;
        while process_cpu_seconds() < until {
            x = x.wrapping_add(std::hint::black_box(1));
        }
        clock.start(Phase::Returns);
        std::thread::sleep(std::time::Duration::from_millis(50));
        timed_apart(Phase::Adam, || std::thread::sleep(std::time::Duration::from_millis(40)));
        let (times, spans) = clock.take();
        assert!(x > 0);
        assert!(times.cpu[Phase::Physics as usize] >= 0.03, "{times:?}");
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
        assert!(times.cores(Phase::Physics) <= cores * 1.05, "{times:?}");
        assert!(times.wall(Phase::Returns) >= 0.05, "{times:?}");
        assert!(times.wall(Phase::Returns) < 0.085, "Adam's sleep moved out: {times:?}");
        assert!(times.wall(Phase::Adam) >= 0.04, "{times:?}");
        let whole = times.wall(Phase::Returns) + times.wall(Phase::Adam);
        assert!(whole >= 0.09, "nothing lost: {times:?}");
        assert_eq!(times.wall(Phase::Updates), 0.0);
        // Every phase's span, in order, one after the other; Adam's time apart inside the span
        // of the phase it ran in.
        let phases: Vec<Phase> = spans.iter().map(|s| s.phase).collect();
        assert_eq!(phases, [Phase::Physics, Phase::Returns]);
        assert!(spans[0].end <= spans[1].start);
        assert!(spans[1].seconds() >= 0.09, "{spans:?}");

        // Timed apart on another thread, handed over.
        clock.start(Phase::Updates);
        let ((), apart) = std::thread::spawn(|| {
            collect_apart(|| timed_apart(Phase::Adam, || std::thread::sleep(std::time::Duration::from_millis(30))))
        })
        .join()
        .unwrap();
        add_apart(apart);
        let (times, spans) = clock.take();
        assert!(times.wall(Phase::Adam) >= 0.03, "{times:?}");
        assert!(
            times.wall(Phase::Updates) < 0.01,
            "the other thread's Adam moved out: {times:?}"
        );
        assert_eq!(spans.iter().map(|s| s.phase).collect::<Vec<_>>(), [Phase::Updates]);
        assert_eq!(
            clock.take(),
            (PhaseTimes::default(), Vec::new()),
            "taken: the clock starts over"
        );
    }
}
