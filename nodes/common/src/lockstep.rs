//! Lockstep: one stand time for every node (docs/stand-time.md).
//!
//! Every node publishes its [`Progress`] on `stand/progress` (fly_msgs/StandProgress): how far in
//! stand time it has taken its inputs, and the stamp of the last message it published on each
//! of its topics. A reader trusts a progress only once it holds those messages ([`Tracker`]),
//! because DDS orders messages per writer, not across topics. Each node then takes its inputs in
//! stamp order up to the slowest of its producers ([`Inbox`]), so what it computes is a function
//! of its input streams, never of their arrival times. fly_drive generates no sample past what
//! the nodes allow ([`Tracker::horizon_ns`]).
//!
//! [`Tracker`] and [`Inbox`] are pure (no DDS, clock or threads); [`source_of`], [`to_msg`] and
//! [`from_msg`] are the wire glue.

use std::collections::{BTreeMap, HashMap, HashSet};

use fly_msgs::{builtin_interfaces::Time, fly::StandProgress, std_msgs::Header};

/// A message's sender: its writer's GUID prefix (one per participant, i.e. per node process).
pub type Source = [u8; 12];

/// The sender of a received message.
pub fn source_of(info: &ros2_client::MessageInfo) -> Source {
    let mut s = [0u8; 12];
    s.copy_from_slice(&info.publisher_gid().as_bytes()[..12]);
    s
}

/// One node's progress (the content of a `StandProgress`), times in ns of stand time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Progress {
    /// The node's name.
    pub node: String,
    /// Inputs taken and outputs published up to here [ns].
    pub stamp_ns: i64,
    /// How far the node lets the drive go on its own account; 0: no limit of its own [ns].
    pub horizon_ns: i64,
    /// Per output topic (resolved name): the stamp of the last message published on it [ns].
    pub last_stamps: Vec<(String, i64)>,
    /// Inputs taken from outside the lockstep so far.
    pub injected: u64,
    /// fly_drive only: the stand's clock mode (`lockstep`, `real_time`); empty otherwise.
    pub clock_mode: String,
    /// The topics (resolved names) the node reads, sorted ([`Tracker::reading`]).
    pub inputs: Vec<String>,
}

impl Progress {
    /// Whether the node publishes on `topic`.
    pub fn publishes(&self, topic: &str) -> bool {
        self.last_stamps.iter().any(|(t, _)| t == topic)
    }
}

/// The message for `p`.
pub fn to_msg(p: &Progress) -> StandProgress {
    StandProgress {
        header: Header {
            stamp: Time::from_nanos(p.stamp_ns),
            frame_id: String::new(),
        },
        node: p.node.clone(),
        horizon: Time::from_nanos(p.horizon_ns),
        topics: p.last_stamps.iter().map(|(t, _)| t.clone()).collect(),
        last_stamps: p
            .last_stamps
            .iter()
            .map(|(_, s)| Time::from_nanos(*s))
            .collect(),
        injected: p.injected,
        clock_mode: p.clock_mode.clone(),
        inputs: p.inputs.clone(),
    }
}

/// The progress a message carries; `None` when its two lists differ in length.
pub fn from_msg(m: &StandProgress) -> Option<Progress> {
    if m.topics.len() != m.last_stamps.len() {
        return None;
    }
    Some(Progress {
        node: m.node.clone(),
        stamp_ns: m.header.stamp.to_nanos(),
        horizon_ns: m.horizon.to_nanos(),
        last_stamps: m
            .topics
            .iter()
            .cloned()
            .zip(m.last_stamps.iter().map(|t| t.to_nanos()))
            .collect(),
        injected: m.injected,
        clock_mode: m.clock_mode.clone(),
        inputs: m.inputs.clone(),
    })
}

#[derive(Debug, Default)]
struct Producer {
    /// Latest stamp received from this source per topic [ns].
    seen: HashMap<String, i64>,
    /// Progress received but not yet confirmed by the data it names, oldest first.
    pending: Vec<Progress>,
    /// The latest confirmed progress.
    confirmed: Option<Progress>,
    /// Announced a progress at all (so it is a lockstep node).
    announced: Option<String>,
}

impl Producer {
    fn settle(&mut self, read: Option<&HashSet<String>>) {
        let seen = &self.seen;
        let ok = |p: &Progress| {
            p.last_stamps.iter().all(|(t, s)| {
                *s <= 0
                    || read.is_some_and(|r| !r.contains(t))
                    || seen.get(t).is_some_and(|got| got >= s)
            })
        };
        // Progress is monotone per node: the newest confirmed one wins.
        if let Some(i) = self.pending.iter().rposition(ok) {
            let p = self.pending.drain(..=i).next_back();
            self.confirmed = p;
        }
    }
}

/// What a node knows of the others' progress (pure).
#[derive(Debug, Default)]
pub struct Tracker {
    producers: HashMap<Source, Producer>,
    /// The live source of each node name (a restarted node supersedes its predecessor).
    by_name: BTreeMap<String, Source>,
    /// Superseded sources whose last progress still names data on its way, by node name: they
    /// hold watermarks and the horizon until it has arrived (a restarted controller's last
    /// commands are placed as every run places them).
    retired: BTreeMap<Source, String>,
    /// Superseded sources all of whose data arrived: still lockstep senders.
    stopped: HashSet<Source>,
    /// The topics this node reads, if it said ([`Tracker::reading`]).
    read: Option<HashSet<String>>,
}

impl Tracker {
    /// Knows nothing yet.
    pub fn new() -> Tracker {
        Tracker::default()
    }

    /// Tells the tracker which topics (resolved names) this node reads: a progress is then
    /// confirmed by the data it names on those topics alone (the node never receives the others).
    pub fn reading<'a>(&mut self, topics: impl IntoIterator<Item = &'a str>) {
        self.read = Some(topics.into_iter().map(str::to_string).collect());
    }

    /// A data message stamped `stamp_ns` arrived on `topic` from `source`.
    pub fn data(&mut self, source: Source, topic: &str, stamp_ns: i64) {
        if self.stopped.contains(&source) {
            return;
        }
        let p = self.producers.entry(source).or_default();
        let e = p.seen.entry(topic.to_string()).or_insert(stamp_ns);
        *e = (*e).max(stamp_ns);
        p.settle(self.read.as_ref());
        if self.retired.contains_key(&source) {
            self.retire(source);
        }
    }

    /// Drops a superseded source once its last progress is confirmed.
    fn retire(&mut self, source: Source) {
        if self
            .producers
            .get(&source)
            .is_none_or(|p| p.pending.is_empty())
        {
            self.producers.remove(&source);
            self.retired.remove(&source);
            self.stopped.insert(source);
        }
    }

    /// A progress message arrived from `source`.
    pub fn progress(&mut self, source: Source, p: Progress) {
        if self.stopped.contains(&source) || self.retired.contains_key(&source) {
            // A superseded node's keep-alive: nothing new.
            return;
        }
        if let Some(old) = self.by_name.insert(p.node.clone(), source) {
            if old != source {
                self.retired.insert(old, p.node.clone());
                self.retire(old);
            }
        }
        let e = self.producers.entry(source).or_default();
        e.announced = Some(p.node.clone());
        e.pending.push(p);
        e.settle(self.read.as_ref());
    }

    /// Whether `source` is a lockstep node (it announced a progress); false for an operator's
    /// tool or a node not heard of yet.
    pub fn is_lockstep(&self, source: &Source) -> bool {
        self.stopped.contains(source)
            || self
                .producers
                .get(source)
                .is_some_and(|p| p.announced.is_some())
    }

    /// Whether every one of `nodes` has announced itself.
    pub fn knows_all<'a>(&self, nodes: impl IntoIterator<Item = &'a str>) -> bool {
        nodes.into_iter().all(|n| self.by_name.contains_key(n))
    }

    /// The names in `nodes` not heard of yet.
    pub fn missing<'a>(&self, nodes: impl IntoIterator<Item = &'a str>) -> Vec<String> {
        nodes
            .into_iter()
            .filter(|n| !self.by_name.contains_key(*n))
            .map(str::to_string)
            .collect()
    }

    /// What keeps `outputs` (resolved topic names this node publishes) from reaching `nodes`
    /// from their first message: a node not heard of yet, or a topic among a node's `inputs`
    /// on which `discovered` (the readers this participant has discovered: topic, source)
    /// holds no reader of that node's participant. Empty: every one is matched.
    pub fn unmatched_readers(
        &self,
        nodes: &[String],
        outputs: &[String],
        discovered: &[(String, Source)],
    ) -> Vec<String> {
        let mut out = Vec::new();
        for n in nodes {
            let (Some(source), Some(p)) = (self.by_name.get(n), self.latest(n)) else {
                out.push(format!("{n} (no progress yet)"));
                continue;
            };
            for t in outputs.iter().filter(|t| p.inputs.contains(t)) {
                if !discovered.iter().any(|(dt, ds)| dt == t && ds == source) {
                    out.push(format!("{n}'s reader of {t}"));
                }
            }
        }
        out
    }

    /// The stand's clock mode as fly_drive announces it (`lockstep`, `real_time`); `None`
    /// before its first progress.
    pub fn stand_clock_mode(&self) -> Option<&str> {
        self.latest("fly_drive")
            .map(|p| p.clock_mode.as_str())
            .filter(|m| !m.is_empty())
    }

    /// The confirmed progress of the live node `name`.
    pub fn confirmed(&self, name: &str) -> Option<&Progress> {
        let s = self.by_name.get(name)?;
        self.producers.get(s)?.confirmed.as_ref()
    }

    /// The latest progress received from `name`, confirmed or not.
    pub fn latest(&self, name: &str) -> Option<&Progress> {
        let p = self.producers.get(self.by_name.get(name)?)?;
        p.pending.last().or(p.confirmed.as_ref())
    }

    /// The live lockstep nodes and their confirmed progress (None before it is confirmed).
    pub fn nodes(&self) -> impl Iterator<Item = (&str, Option<&Progress>)> {
        self.by_name.iter().map(|(n, s)| {
            (
                n.as_str(),
                self.producers.get(s).and_then(|p| p.confirmed.as_ref()),
            )
        })
    }

    /// Up to where every live lockstep publisher of `topic` is known to have published on it
    /// [ns]: the minimum, over them, of their confirmed progress and the last stamp received on
    /// the topic. `None` when no live lockstep node publishes it; `Some(i64::MIN)` while one is
    /// not confirmed yet.
    pub fn watermark_ns(&self, topic: &str) -> Option<i64> {
        let mut w: Option<i64> = None;
        for s in self.by_name.values().chain(self.retired.keys()) {
            let Some(p) = self.producers.get(s) else {
                continue;
            };
            let publishes = p.confirmed.as_ref().is_some_and(|c| c.publishes(topic))
                || p.pending.iter().any(|c| c.publishes(topic));
            if !publishes {
                continue;
            }
            let at = p
                .confirmed
                .as_ref()
                .map_or(i64::MIN, |c| c.stamp_ns)
                .max(p.seen.get(topic).copied().unwrap_or(i64::MIN));
            w = Some(w.map_or(at, |x| x.min(at)));
        }
        w
    }

    /// The stand time fly_drive may generate up to [ns]: the minimum over every live node but
    /// `me` of its horizon, or its progress plus `loop_delay_ns` when it publishes
    /// `command_topic`, or plus `window_ns` otherwise. `None` when there is no other node; a node
    /// not confirmed yet allows nothing (`i64::MIN`).
    pub fn horizon_ns(
        &self,
        me: &str,
        command_topic: &str,
        loop_delay_ns: i64,
        window_ns: i64,
    ) -> Option<i64> {
        self.horizon_of(me, command_topic, loop_delay_ns, window_ns)
            .map(|(_, h)| h)
    }

    /// [`Tracker::horizon_ns`] and the node that sets it (the first by name on a tie).
    pub fn horizon_of(
        &self,
        me: &str,
        command_topic: &str,
        loop_delay_ns: i64,
        window_ns: i64,
    ) -> Option<(String, i64)> {
        let mut h: Option<(&str, i64)> = None;
        let retired = self.retired.iter().map(|(s, n)| {
            (
                n.as_str(),
                self.producers.get(s).and_then(|p| p.confirmed.as_ref()),
            )
        });
        for (name, p) in self.nodes().chain(retired) {
            if name == me {
                continue;
            }
            let allowed = match p {
                None => i64::MIN,
                Some(p) if p.horizon_ns > 0 => p.horizon_ns,
                Some(p) if p.publishes(command_topic) => p.stamp_ns.saturating_add(loop_delay_ns),
                Some(p) => p.stamp_ns.saturating_add(window_ns),
            };
            if h.is_none_or(|(_, x)| allowed < x) {
                h = Some((name, allowed));
            }
        }
        h.map(|(n, x)| (n.to_string(), x))
    }
}

/// Inputs of a node, taken in stamp order (pure). Ties go by input index, then arrival.
#[derive(Debug)]
pub struct Inbox<M> {
    items: BTreeMap<(i64, u8, u64), M>,
    seq: u64,
}

impl<M> Default for Inbox<M> {
    fn default() -> Self {
        Inbox {
            items: BTreeMap::new(),
            seq: 0,
        }
    }
}

impl<M> Inbox<M> {
    /// Empty.
    pub fn new() -> Inbox<M> {
        Inbox::default()
    }

    /// Holds `m`, stamped `stamp_ns`, from input number `input`.
    pub fn push(&mut self, stamp_ns: i64, input: u8, m: M) {
        self.seq += 1;
        self.items.insert((stamp_ns, input, self.seq), m);
    }

    /// The oldest held message stamped at or before `limit_ns`, with its stamp.
    pub fn pop_until(&mut self, limit_ns: i64) -> Option<(i64, M)> {
        let (&(s, _, _), _) = self.items.first_key_value()?;
        if s > limit_ns {
            return None;
        }
        self.items.pop_first().map(|((s, _, _), m)| (s, m))
    }

    /// Messages held.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Nothing held.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Stamp of the oldest held message.
    pub fn oldest_ns(&self) -> Option<i64> {
        self.items.first_key_value().map(|(k, _)| k.0)
    }
}

/// The stand time up to which a node may take its inputs: the minimum of the watermarks of its
/// `inputs` that some lockstep node publishes ([`Tracker::watermark_ns`]); `None` when none
/// does (then it takes them as they come).
pub fn input_limit_ns<'a>(t: &Tracker, inputs: impl IntoIterator<Item = &'a str>) -> Option<i64> {
    inputs
        .into_iter()
        .filter_map(|topic| t.watermark_ns(topic))
        .min()
}

/// One input a node took ([`Intake::take`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Taken<M> {
    /// Its stamp [ns on the wire]; for an injected input, the node's present time.
    pub stamp_ns: i64,
    /// Its input index.
    pub input: u8,
    /// Taken from outside the lockstep (no progress from its sender, or no stamp).
    pub injected: bool,
    /// The message.
    pub msg: M,
}

/// A node's inputs under the protocol (pure): held until every node in `wait_for` has
/// announced, then taken in stamp order ([`Inbox`]) up to [`input_limit_ns`] of the input topics;
/// a message from a sender that announces no progress, or without a stamp, is taken at once at
/// the node's present time and counted as injected.
#[derive(Debug)]
pub struct Intake<M> {
    wait_for: Vec<String>,
    topics: Vec<String>,
    early: Vec<(Source, u8, Option<i64>, M)>,
    inbox: Inbox<(u8, bool, M)>,
    present_ns: i64,
    injected: u64,
}

impl<M> Intake<M> {
    /// Inputs on `topics` (resolved names, by input index), waiting for `wait_for`; present
    /// time `start_ns` until something is taken.
    pub fn new(wait_for: Vec<String>, topics: Vec<String>, start_ns: i64) -> Intake<M> {
        Intake {
            wait_for,
            topics,
            early: Vec::new(),
            inbox: Inbox::new(),
            present_ns: start_ns,
            injected: 0,
        }
    }

    /// Every node waited for has announced itself.
    pub fn ready(&self, t: &Tracker) -> bool {
        t.knows_all(self.wait_for.iter().map(String::as_str))
    }

    /// The nodes waited for and not heard of yet.
    pub fn missing(&self, t: &Tracker) -> Vec<String> {
        t.missing(self.wait_for.iter().map(String::as_str))
    }

    /// The input topics.
    pub fn topics(&self) -> &[String] {
        &self.topics
    }

    /// A message on input `input` from `source`, header stamp `stamp_ns` (wire ns; `None` for
    /// an unstamped message) arrived; it is recorded in `t` and held.
    pub fn arrive(
        &mut self,
        t: &mut Tracker,
        source: Source,
        input: u8,
        stamp_ns: Option<i64>,
        m: M,
    ) {
        if let (Some(s), Some(topic)) = (stamp_ns, self.topics.get(usize::from(input))) {
            t.data(source, topic, s);
        }
        if self.ready(t) {
            self.hold(t, source, input, stamp_ns, m);
        } else {
            self.early.push((source, input, stamp_ns, m));
        }
    }

    fn hold(&mut self, t: &Tracker, source: Source, input: u8, stamp_ns: Option<i64>, m: M) {
        match stamp_ns {
            Some(s) if t.is_lockstep(&source) => self.inbox.push(s, input, (input, false, m)),
            _ => self.inbox.push(self.present_ns, input, (input, true, m)),
        }
    }

    /// Takes, in stamp order, everything that may be taken now (nothing before [`Self::ready`]),
    /// and advances the present time to the input limit.
    pub fn take(&mut self, t: &Tracker) -> Vec<Taken<M>> {
        if !self.ready(t) {
            return Vec::new();
        }
        for (s, i, st, m) in std::mem::take(&mut self.early) {
            self.hold(t, s, i, st, m);
        }
        let limit = input_limit_ns(t, self.topics.iter().map(String::as_str));
        let until = limit.unwrap_or(i64::MAX).max(self.present_ns);
        let mut out = Vec::new();
        while let Some((stamp_ns, (input, injected, msg))) = self.inbox.pop_until(until) {
            self.injected += u64::from(injected);
            self.present_ns = self.present_ns.max(stamp_ns);
            out.push(Taken {
                stamp_ns,
                input,
                injected,
                msg,
            });
        }
        if let Some(l) = limit {
            self.present_ns = self.present_ns.max(l);
        }
        out
    }

    /// The stand time up to which inputs have been taken [wire ns].
    pub fn present_ns(&self) -> i64 {
        self.present_ns
    }

    /// Inputs taken from outside the lockstep so far.
    pub fn injected(&self) -> u64 {
        self.injected
    }

    /// Messages held, not taken yet.
    pub fn held(&self) -> usize {
        self.inbox.len() + self.early.len()
    }
}

/// `lockstep_wait_for` and its parsing live with the parameter tables (`fly_cores::params`).
pub use fly_cores::params::{parse_names, WAIT_FOR};

/// The `lockstep_wait_for` declaration, with the node's own default (comma-separated names).
pub fn wait_for_spec(default: &str) -> crate::ParamSpec {
    crate::ParamSpec::string(WAIT_FOR, default).describe(fly_cores::params::WAIT_FOR_DESCRIPTION)
}

/// Paces a progress that holds nobody on the loop's critical path (the recorder's, the
/// experiment's promise): it goes out when it moved `step_ns` past the last one sent, else
/// `trail` of wall time after it moved less. Only the stand's speed depends on it, never its
/// record. The caller sleeps until [`Pace::deadline`] and then calls [`Pace::fire`].
#[derive(Debug, Clone)]
pub struct Pace {
    step_ns: i64,
    trail: std::time::Duration,
    sent_ns: i64,
    deadline: Option<std::time::Instant>,
    fired: bool,
}

impl Pace {
    pub fn new(step_ns: i64, trail: std::time::Duration) -> Pace {
        Pace {
            step_ns,
            trail,
            sent_ns: i64::MIN,
            deadline: None,
            fired: false,
        }
    }

    /// Whether a progress stamped `stamp_ns` goes out now (`changed`: it differs from the last
    /// one sent); if not and it changed, a trailing send is scheduled.
    pub fn due(&mut self, stamp_ns: i64, changed: bool, now: std::time::Instant) -> bool {
        let small = stamp_ns < self.sent_ns.saturating_add(self.step_ns);
        if small && !std::mem::take(&mut self.fired) {
            if changed && self.deadline.is_none() {
                self.deadline = Some(now + self.trail);
            }
            return false;
        }
        self.deadline = None;
        self.sent_ns = stamp_ns;
        true
    }

    /// When the trailing send is due (None: nothing waits).
    pub fn deadline(&self) -> Option<std::time::Instant> {
        self.deadline
    }

    /// The trailing send's time has come: the next [`Pace::due`] says yes.
    pub fn fire(&mut self) {
        self.deadline = None;
        self.fired = true;
    }
}

/// Sleeps until `deadline`; never returns for None (a `select!` branch).
pub async fn sleep_until(deadline: Option<std::time::Instant>) {
    match deadline {
        Some(t) => tokio::time::sleep_until(t.into()).await,
        None => std::future::pending().await,
    }
}

/// A node's link to `stand/progress`: its [`Tracker`] and its own progress publisher.
pub struct Link {
    /// What is known of the other nodes.
    pub tracker: Tracker,
    name: String,
    sub: crate::Sub<StandProgress>,
    publisher: crate::Pub<StandProgress>,
    last: Option<Progress>,
}

impl Link {
    /// Subscribes to and publishes on `stand/progress` as the node.
    pub fn new(node: &mut crate::FlyNode) -> Result<Link, crate::NodeError> {
        let name = node.name().to_string();
        Ok(Link {
            tracker: Tracker::new(),
            sub: node.subscription(&fly_msgs::topics::STAND_PROGRESS)?,
            publisher: node.publisher(&fly_msgs::topics::STAND_PROGRESS)?,
            name,
            last: None,
        })
    }

    /// The next progress received from another node, already given to the tracker; `Ok(None)`
    /// for one that is malformed or the node's own.
    pub async fn recv(&mut self) -> Result<Option<(Source, Progress)>, crate::topic::ReceiveError> {
        let (m, info) = self.sub.recv().await?;
        let Some(p) = from_msg(&m) else {
            return Ok(None);
        };
        if p.node == self.name && self.publisher_source().as_ref() == Some(&source_of(&info)) {
            return Ok(None);
        }
        let s = source_of(&info);
        self.tracker.progress(s, p.clone());
        Ok(Some((s, p)))
    }

    /// Takes every progress already received without waiting; how many.
    pub fn drain(&mut self) -> usize {
        let mut n = 0;
        while let Ok(Some((m, info))) = self.sub.try_recv() {
            if let Some(p) = from_msg(&m) {
                if p.node != self.name
                    || self.publisher_source().as_ref() != Some(&source_of(&info))
                {
                    self.tracker.progress(source_of(&info), p);
                    n += 1;
                }
            }
        }
        n
    }

    fn publisher_source(&self) -> Option<Source> {
        let g = self.publisher.inner().gid();
        let mut s = [0u8; 12];
        s.copy_from_slice(&g.as_bytes()[..12]);
        Some(s)
    }

    /// Publishes the node's progress (`node` is filled in) unless it equals the last one.
    pub fn publish(&mut self, mut p: Progress) -> Result<bool, crate::topic::PublishError> {
        p.node.clone_from(&self.name);
        if let Some(read) = &self.tracker.read {
            p.inputs = read.iter().cloned().collect();
            p.inputs.sort();
        }
        if self.last.as_ref() == Some(&p) {
            return Ok(false);
        }
        self.publisher.publish(to_msg(&p))?;
        self.last = Some(p);
        Ok(true)
    }

    /// Publishes the last progress again: a liveness keep-alive, once a second of wall time.
    /// A node publishes only when its progress changes, so one transient-local sample lost and
    /// never repaired (seen on a machine at load average 30: the drive waited for good for
    /// fly_plant's first progress) would hold its readers for good. Changes no record.
    pub fn republish(&mut self) -> Result<(), crate::topic::PublishError> {
        if let Some(p) = &self.last {
            self.publisher.publish(to_msg(p))?;
        }
        Ok(())
    }

    /// Before its first progress (its announcement) a node started with `lockstep_readers`
    /// waits here until its writers on `outputs` have matched the readers of those nodes (as
    /// their progress lists them in `inputs`): a volatile writer's messages published before a
    /// reader matched never reach it, so a restarted controller's first status or command could
    /// be missing from one run's bag and not another's. Logs an error naming what is missing
    /// after 5 s of waiting, and again when that changes.
    /// `Ok(false)`: shut down while waiting.
    pub async fn await_readers(
        &mut self,
        participant: &rustdds::DomainParticipant,
        nodes: &[String],
        outputs: &[String],
        shutdown: &crate::Shutdown,
    ) -> Result<bool, crate::topic::ReceiveError> {
        let started = std::time::Instant::now();
        let mut told: Option<Vec<String>> = None;
        loop {
            let missing = self.unmatched_readers(participant, nodes, outputs);
            if missing.is_empty() {
                if told.is_some() {
                    log::info!("lockstep: every reader of this node's outputs is matched");
                }
                return Ok(true);
            }
            if started.elapsed() > std::time::Duration::from_secs(5)
                && told.as_ref() != Some(&missing)
            {
                log::error!(
                    "lockstep: waiting {:.0} s to announce this node until its outputs are matched by: {}",
                    started.elapsed().as_secs_f64(),
                    missing.join(", ")
                );
                told = Some(missing);
            }
            tokio::select! {
                _ = shutdown.wait() => return Ok(false),
                r = self.recv() => { r?; }
                _ = tokio::time::sleep(std::time::Duration::from_millis(20)) => {}
            }
        }
    }

    /// The readers of `outputs` that `nodes` (as their progress lists their inputs) have and
    /// `participant` has not discovered yet ([`Tracker::unmatched_readers`]); empty: all there.
    pub fn unmatched_readers(
        &self,
        participant: &rustdds::DomainParticipant,
        nodes: &[String],
        outputs: &[String],
    ) -> Vec<String> {
        let discovered: Vec<(String, Source)> = participant
            .discovered_readers()
            .iter()
            .filter_map(|r| {
                let dds = r.subscription_topic_data.topic_name();
                let ros = dds.strip_prefix("rt")?;
                let mut s = [0u8; 12];
                s.copy_from_slice(&r.reader_proxy.remote_reader_guid.to_bytes()[..12]);
                Some((ros.to_string(), s))
            })
            .collect();
        let mut discovered = discovered;
        // Composed: the process's nodes read in process (crate::intra).
        if let Some(intra) = crate::intra::Intra::get() {
            for t in outputs {
                discovered.extend(intra.topic(t).readers().into_iter().map(|s| (t.clone(), s)));
            }
        }
        self.tracker.unmatched_readers(nodes, outputs, &discovered)
    }

    /// Waits up to `max` until every reader has acknowledged the progress published.
    pub fn wait_acknowledged(&self, max: std::time::Duration) -> bool {
        self.publisher.wait_acknowledged(max)
    }

    /// The resolved `stand/progress` topic.
    pub fn topic(&self) -> &str {
        self.publisher.topic()
    }

    /// The last progress published.
    pub fn last(&self) -> Option<&Progress> {
        self.last.as_ref()
    }

    /// The node's name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

impl crate::topic::Acknowledged for Link {
    fn topic(&self) -> &str {
        Link::topic(self)
    }
    fn wait_acknowledged(&self, max: std::time::Duration) -> bool {
        Link::wait_acknowledged(self, max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: Source = [1; 12];
    const B: Source = [2; 12];

    fn prog(node: &str, stamp: i64, topics: &[(&str, i64)]) -> Progress {
        Progress {
            node: node.into(),
            stamp_ns: stamp,
            last_stamps: topics.iter().map(|(t, s)| (t.to_string(), *s)).collect(),
            ..Progress::default()
        }
    }

    #[test]
    fn a_progress_counts_only_once_the_data_it_names_has_arrived() {
        let mut t = Tracker::new();
        t.progress(A, prog("est", 100, &[("/fly/stroke", 90)]));
        assert_eq!(t.confirmed("est"), None);
        assert_eq!(t.watermark_ns("/fly/stroke"), Some(i64::MIN));
        t.data(A, "/fly/stroke", 90);
        assert_eq!(t.confirmed("est").map(|p| p.stamp_ns), Some(100));
        assert_eq!(t.watermark_ns("/fly/stroke"), Some(100));
        // A later progress naming nothing new confirms at once.
        t.progress(A, prog("est", 150, &[("/fly/stroke", 90)]));
        assert_eq!(t.watermark_ns("/fly/stroke"), Some(150));
        // Data alone moves the watermark of its topic (messages arrive in order per writer).
        t.data(A, "/fly/stroke", 170);
        assert_eq!(t.watermark_ns("/fly/stroke"), Some(170));
        assert_eq!(t.watermark_ns("/fly/other"), None);
    }

    #[test]
    fn a_restarted_node_supersedes_its_predecessor() {
        let mut t = Tracker::new();
        t.progress(A, prog("ctl", 100, &[("/fly/drive/command", 0)]));
        t.progress(B, prog("ctl", 40, &[("/fly/drive/command", 0)]));
        assert_eq!(t.confirmed("ctl").map(|p| p.stamp_ns), Some(40));
        // The predecessor owed nothing: gone from the horizon, still a lockstep sender.
        assert!(t.is_lockstep(&A));
        assert!(t.is_lockstep(&B));
        assert_eq!(
            t.horizon_ns("drive", "/fly/drive/command", 20, 50),
            Some(60)
        );
        // Its keep-alive changes nothing.
        t.progress(A, prog("ctl", 100, &[("/fly/drive/command", 0)]));
        assert_eq!(
            t.horizon_ns("drive", "/fly/drive/command", 20, 50),
            Some(60)
        );
    }

    #[test]
    fn unmatched_readers_name_what_is_missing_for_the_topics_a_node_reads() {
        let mut t = Tracker::new();
        let nodes = vec!["rec".to_string()];
        let outs = vec!["/s".to_string(), "/c".to_string()];
        assert_eq!(
            t.unmatched_readers(&nodes, &outs, &[]),
            ["rec (no progress yet)"]
        );
        let p = Progress {
            node: "rec".into(),
            inputs: vec!["/s".into(), "/x".into()],
            ..Progress::default()
        };
        t.progress(A, p);
        // It reads /s (not /c): only its reader of /s counts, and only from its participant.
        assert_eq!(
            t.unmatched_readers(&nodes, &outs, &[("/s".into(), B)]),
            ["rec's reader of /s"]
        );
        assert!(t
            .unmatched_readers(&nodes, &outs, &[("/s".into(), A)])
            .is_empty());
    }

    #[test]
    fn a_superseded_node_holds_the_horizon_until_its_last_data_arrived() {
        // The old controller announced a command at 100 that is still on its way when the new
        // one (started at 100) announces itself: the drive must not pass 100 + delay on the
        // new one's word, or the old command would be late in one run and not in another.
        let cmd = "/fly/drive/command";
        let mut t = Tracker::new();
        t.progress(A, prog("ctl", 80, &[(cmd, 80)]));
        t.data(A, cmd, 80);
        t.progress(A, prog("ctl", 100, &[(cmd, 100)]));
        t.progress(B, prog("ctl", 100, &[(cmd, 0)]));
        assert_eq!(t.horizon_ns("drive", cmd, 20, 50), Some(100));
        assert_eq!(t.watermark_ns(cmd), Some(80));
        t.data(A, cmd, 100);
        assert_eq!(t.horizon_ns("drive", cmd, 20, 50), Some(120));
        assert_eq!(t.watermark_ns(cmd), Some(100));
        assert!(t.is_lockstep(&A));
    }

    #[test]
    fn the_drive_horizon_is_the_slowest_allowance() {
        let mut t = Tracker::new();
        assert_eq!(t.horizon_ns("drive", "/c", 20, 50), None);
        t.progress(A, prog("ctl", 100, &[("/c", 0)]));
        t.progress(B, prog("rec", 90, &[]));
        assert_eq!(t.horizon_ns("drive", "/c", 20, 50), Some(120));
        t.progress([3; 12], prog("drive", 0, &[]));
        let mut hold = prog("exp", 10, &[]);
        hold.horizon_ns = 105;
        t.progress([4; 12], hold);
        assert_eq!(t.horizon_ns("drive", "/c", 20, 50), Some(105));
        t.progress([5; 12], prog("slow", 1, &[("/x", 5)]));
        assert_eq!(t.horizon_ns("drive", "/c", 20, 50), Some(i64::MIN));
    }

    #[test]
    fn the_inbox_releases_in_stamp_order_up_to_the_limit() {
        let mut b = Inbox::new();
        b.push(30, 0, "w30");
        b.push(10, 1, "t10");
        b.push(10, 0, "w10");
        b.push(20, 1, "t20");
        let mut got = Vec::new();
        while let Some((_, m)) = b.pop_until(20) {
            got.push(m);
        }
        assert_eq!(got, ["w10", "t10", "t20"]);
        assert_eq!(b.oldest_ns(), Some(30));
    }

    #[test]
    fn an_intake_waits_then_takes_lockstep_inputs_in_order_and_injects_the_rest() {
        let mut t = Tracker::new();
        t.reading(["/w"]);
        let mut i: Intake<&str> = Intake::new(vec!["plant".into()], vec!["/w".into()], 0);
        i.arrive(&mut t, A, 0, Some(20), "w20");
        assert!(i.take(&t).is_empty(), "held until the plant announced");
        // The plant's progress names a topic this node does not read: confirmed all the same.
        t.progress(A, prog("plant", 10, &[("/w", 20), ("/other", 5)]));
        assert_eq!(t.confirmed("plant").map(|p| p.stamp_ns), Some(10));
        i.arrive(&mut t, A, 0, Some(10), "w10");
        i.arrive(&mut t, B, 0, Some(1), "operator");
        let got: Vec<_> = i
            .take(&t)
            .into_iter()
            .map(|x| (x.msg, x.stamp_ns, x.injected))
            .collect();
        // The operator's message is taken at the present time it arrived at (nothing taken yet).
        assert_eq!(
            got,
            [
                ("operator", 0, true),
                ("w10", 10, false),
                ("w20", 20, false)
            ]
        );
        assert_eq!((i.present_ns(), i.injected(), i.held()), (20, 1, 0));
    }

    #[test]
    fn a_paced_progress_goes_out_per_step_or_after_its_trail() {
        let t0 = std::time::Instant::now();
        let trail = std::time::Duration::from_millis(2);
        let mut p = Pace::new(10, trail);
        assert!(p.due(100, true, t0), "the first goes out");
        assert!(!p.due(105, true, t0), "less than a step: held");
        assert_eq!(p.deadline(), Some(t0 + trail));
        assert!(
            !p.due(107, true, t0 + trail / 2),
            "still held, same deadline"
        );
        assert_eq!(p.deadline(), Some(t0 + trail));
        p.fire();
        assert!(p.due(107, true, t0 + trail), "the trailing send");
        assert_eq!(p.deadline(), None);
        assert!(p.due(117, true, t0 + trail), "a whole step: at once");
        assert!(
            !p.due(117, false, t0 + trail) && p.deadline().is_none(),
            "unchanged: nothing waits"
        );
    }

    #[test]
    fn messages_round_trip() {
        let mut p = prog("n", 5, &[("/a", 3), ("/b", 0)]);
        p.horizon_ns = 9;
        p.injected = 2;
        assert_eq!(from_msg(&to_msg(&p)), Some(p));
    }
}
