"""EANT2's adaptive rule (``eant2_adaptive``): the paper's loop with a budget that follows progress.

The paper's rule (``eant2.algorithm``) gives every new structure the same effort, two CMA-ES
runs of up to 500 iterations from ``sigma0`` on every weight, and never optimises a parent
again. Kassahun & Sommer's EANT explores new structures "whenever it is not possible to further
exploit the structures found so far"; this rule does that with levers, each a parameter of
``AdaptiveParams`` that can be switched off on its own (all off: the paper's rule, generation
for generation):

- ``race_iterations``: a new structure first gets a short race; only one that beats its parent
  is run on to the full budget (successive halving's idea, in two rounds); one that lost is
  not selected, so the population does not fill with copies of its parent's function. A
  generation in
  which no race is won doubles the next generation's races (up to half the cap), a won race
  brings them back to ``race_iterations``, so that where small steps no longer show a gain,
  each candidate gets more before it is judged;
- ``continue_improving``: an individual whose last run was still improving when its cap stopped
  it is exploited further and spawns no children; the others explore. A run counts as improving
  unless its best fitness stalled (``cma_stagnation_iterations``, ``cma_stagnation_tol``);
- ``inherit``: a child's first ``inherit_runs`` runs start from its parent's final search
  distribution on the weights they share, ``sigma0`` on its new genes only
  (``eant2.inheritance``); its other runs, if any, from the parent's weights with
  ``wide_sigma`` on every weight, so that a structure whose old weights must move far (a
  parent at a poor local optimum) is not held near them;
- ``step_sizes="scaled"``: without inheritance, each inherited weight's step size is scaled to
  its magnitude instead of one ``sigma0`` for all;
- ``mutation_add_memory`` (with ``mutation_add_recurrent``): memory in one mutation, a hidden
  neuron that reads its own last output; both apply on episodic tasks only;
- ``mutation_subnetwork_input_sd``: a new neuron's input weights drawn, not 0, so it does not
  start at the saddle where its input and output weights must both move at once (its output
  weight stays 0: the child still computes its parent's function);
- ``restarts`` (off by default): a structure whose run stalled at a poor optimum is searched
  again from scratch, as the fixed network's IPOP restarts do, instead of only through children
  that start from that optimum.
- ``fresh_memory`` (off by default): a child that adds memory (a recurrent connection) is
  searched from scratch in one full run instead of raced from its parent's optimum, which a
  controller without memory reached and which a controller with memory rarely shares.

The settings, what each lever measured and what was tried and dropped: docs/design.md, "The
adaptive rule".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from eant2.algorithm import EANT2, EANT2Params, EANT2State, cma_metrics, population_metrics
from eant2.cmaes import MAX_ITERATIONS, STD_TOL, CMAESResult
from eant2.episodic import SOLVED, EpisodicTask
from eant2.exploitation import OptimiseJob
from eant2.exploration import ancestry_of, job_seed, mutation_rng, spawn_children
from eant2.genome import Genome
from eant2.inheritance import STEP_SIZES, child_covariance, gene_origin
from eant2.mutation import MutationParams
from eant2.network import compile
from eant2.protocol import ALGORITHMS, Metrics, Task
from eant2.selection import Individual, select

__all__ = ["PAPER_RULE", "AdaptiveEANT2", "AdaptiveParams"]


@dataclasses.dataclass(frozen=True)
class AdaptiveParams(EANT2Params):
    """``EANT2Params`` with the adaptive rule's levers (module docstring); the defaults are its
    one setting for every task, the inherited fields keep the paper's meaning.

    Changed defaults: one CMA-ES run per child (``cma_runs_per_child``), new neurons' input
    weights ~ N(0, 1/k) (``mutation_subnetwork_input_sd``), and on episodic tasks recurrent
    connections and memory neurons among the operators. ``race_margin``: a race beats its parent
    when its fitness exceeds the parent's by more than this fraction of the parent's magnitude.
    ``inherit_min_std``: inherited (and ``scaled``) step sizes are raised to at least this, so a
    converged parent does not freeze its child's shared weights. ``step_relative``: the scale of
    ``step_sizes="scaled"``. ``restarts``: per generation, that many of the best individuals
    not run on (``continue_improving``) get a fresh CMA-ES run on their own structure beside their
    children, from zero weights with ``sigma0`` on every weight (off by default).
    ``fresh_memory``: a child with more recurrent connections than its parent (new memory) is
    not raced from its parent's optimum but searched from scratch, as a restart (off by default).
    """

    cma_runs_per_child: int = 1
    mutation_add_recurrent: float = 0.2
    mutation_add_memory: float = 0.25
    mutation_subnetwork_input_sd: float = 1.0
    race_iterations: int | None = 10
    race_margin: float = 0.0
    continue_improving: bool = True
    cma_stagnation_iterations: int | None = 20
    cma_stagnation_tol: float = 1e-3
    inherit: bool = True
    inherit_runs: int = 1
    wide_sigma: float = 1.0
    inherit_min_std: float = 0.05
    step_sizes: str = "uniform"
    step_relative: float = 0.2
    restarts: int = 0
    fresh_memory: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.race_iterations is not None:
            _check_int("race_iterations", self.race_iterations, 1)
            if self.race_iterations >= self.cma_max_iterations:
                raise ValueError(
                    f"AdaptiveParams.race_iterations={self.race_iterations} must be below "
                    f"cma_max_iterations={self.cma_max_iterations} (or None: no races)"
                )
        if self.cma_stagnation_iterations is not None:
            _check_int("cma_stagnation_iterations", self.cma_stagnation_iterations, 1)
        _check_int("inherit_runs", self.inherit_runs, 1)
        _check_int("restarts", self.restarts, 0)
        if self.inherit_runs > self.cma_runs_per_child:
            raise ValueError(
                f"AdaptiveParams.inherit_runs={self.inherit_runs} exceeds "
                f"cma_runs_per_child={self.cma_runs_per_child}"
            )
        if not (isinstance(self.wide_sigma, int | float) and np.isfinite(self.wide_sigma)):
            raise ValueError(
                f"AdaptiveParams.wide_sigma must be a finite number > 0, got {self.wide_sigma!r}"
            )
        if self.wide_sigma <= 0:
            raise ValueError(
                f"AdaptiveParams.wide_sigma must be a finite number > 0, got {self.wide_sigma!r}"
            )
        for name in ("race_margin", "cma_stagnation_tol", "inherit_min_std", "step_relative"):
            value = getattr(self, name)
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if not ok or not np.isfinite(value) or value < 0:
                raise ValueError(
                    f"AdaptiveParams.{name} must be a finite number >= 0, got {value!r}"
                )
        for name in ("continue_improving", "inherit", "fresh_memory"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"AdaptiveParams.{name} must be true or false")
        if self.step_sizes not in STEP_SIZES:
            raise ValueError(
                f"AdaptiveParams.step_sizes must be one of {', '.join(STEP_SIZES)}; "
                f"got {self.step_sizes!r}"
            )
        if self.continue_improving and self.cma_stagnation_iterations is None:
            raise ValueError(
                "AdaptiveParams.continue_improving needs cma_stagnation_iterations: without a "
                "stagnation stop every capped run would count as still improving"
            )
        if self.continue_improving and self.exploit_population:
            raise ValueError(
                "AdaptiveParams: continue_improving and exploit_population both re-optimise "
                "parents; choose one"
            )

    @property
    def keeps_distribution(self) -> bool:
        """Whether runs must return their final search distribution (some lever reads it)."""
        return self.inherit or self.continue_improving or self.race_iterations is not None


#: The levers all off: the paper's rule, as ``AdaptiveParams`` (its runs equal ``EANT2``'s).
PAPER_RULE: dict[str, object] = {
    "cma_runs_per_child": EANT2Params.cma_runs_per_child,
    "mutation_add_recurrent": EANT2Params.mutation_add_recurrent,
    "mutation_add_memory": EANT2Params.mutation_add_memory,
    "mutation_subnetwork_input_sd": EANT2Params.mutation_subnetwork_input_sd,
    "race_iterations": None,
    "continue_improving": False,
    "cma_stagnation_iterations": None,
    "inherit": False,
    "step_sizes": "uniform",
}


@dataclasses.dataclass(frozen=True)
class _Job:
    """A job of one round and what its result becomes: ``kind`` "child" (``origin``: its
    parent, None in generation 0), "exploit" (``origin``: the parent run on)."""

    job: OptimiseJob
    kind: str
    origin: Individual | None
    structure: int  # index into the generation's structures (several runs of one structure)
    raced: bool = False  # a race: its result is run on if it beats its parent


@ALGORITHMS.register(
    "eant2_adaptive", AdaptiveParams, (EANT2State, Individual, Genome), execution=True
)
class AdaptiveEANT2(EANT2):
    """EANT2 by the adaptive rule (docs/design.md, "The adaptive rule"): ``params`` its levers
    (``AdaptiveParams``), ``execution`` where the CMA-ES jobs run, as for ``EANT2``; everything
    else (checkpoints, ``best``, metrics) is ``EANT2``'s, with the metrics ``exploited``,
    ``raced``, ``race_winners`` and ``race_iterations`` added."""

    params: AdaptiveParams

    def __init__(self, params: AdaptiveParams, execution: object = None) -> None:
        if not isinstance(params, AdaptiveParams):
            raise TypeError(f"AdaptiveEANT2: params must be AdaptiveParams, got {params!r}")
        super().__init__(params, execution)  # type: ignore[arg-type]
        p = params
        self.full = dataclasses.replace(
            self.cma,
            stagnation_iterations=p.cma_stagnation_iterations,
            stagnation_tol=p.cma_stagnation_tol,
            keep_distribution=p.keeps_distribution,
        )
        self.racing = p.race_iterations is not None

    def check_task(self, task: Task | EpisodicTask) -> None:
        """Recurrent operators are off on a one-step task (not refused: the setting is one for
        every task); a memory start is refused there, as by ``EANT2``."""
        if not isinstance(task, EpisodicTask) and self.params.initial_structure != "minimal":
            super().check_task(task)
        else:
            self.check_protocol(task)

    def mutation_for(self, task: Task | EpisodicTask) -> MutationParams:
        """The operators that apply to ``task``: no recurrent ones on a one-step task."""
        if isinstance(task, EpisodicTask):
            return self.mutation
        return dataclasses.replace(self.mutation, add_recurrent=0.0, add_memory=0.0)

    def step(self, state: EANT2State) -> tuple[EANT2State, Metrics]:
        """Generation ``state.generation``: 0 optimises the initial network; every later one
        runs on the improving individuals, races the others' children, runs on the winners
        and selects."""
        if state.solution is not None:
            return state, dict(state.solved_metrics)
        g, p = state.generation, self.params
        parents = state.population
        if g == 0:
            exploit: list[Individual] = []
            children: list[Genome] = [self.minimal_genome(state.task, state.entropy)]
            origins: list[Individual | None] = [None]
        else:
            exploit = [ind for ind in parents if p.continue_improving and ind.improving]
            explore = [ind for ind in parents if not (p.continue_improving and ind.improving)]
            per = p.children_per_individual
            mutation = self.mutation_for(state.task)
            children = spawn_children(explore, per, mutation_rng(state.entropy, g), mutation)
            origins = [ind for ind in explore for _ in range(per)]
        restart = list(explore[: p.restarts]) if g > 0 else []  # the population is ranked
        carried: Sequence[Individual] = parents
        if p.exploit_population:  # the parents again, as new structures (EANT2's switch)
            children, origins = (
                [*children, *(ind.genome for ind in parents)],
                [
                    *origins,
                    *parents,
                ],
            )
            carried = ()
        racing = self.racing and g > 0 and bool(children)
        length = self._race_length(state)
        first = self._first_round(
            state, children, origins, exploit, length if racing else None, restart
        )
        results = self._executor_for(state.task).map([j.job for j in first])
        done = self._solved_in(state, first, results, state.evaluations)
        rounds = [(first, results)]
        if done is None and racing:
            second = self._second_round(state, first, results, length)
            if second:
                more = self._executor_for(state.task).map([j.job for j in second])
                before = state.evaluations + sum(r.evaluations for r in results)
                done = self._solved_in(state, second, more, before)
                rounds.append((second, more))
        everything = [r for _, rs in rounds for r in rs]
        population = self._select(state, carried, rounds)
        evaluations = state.evaluations + sum(r.evaluations for r in everything)
        winners = len(rounds[1][0]) if len(rounds) > 1 else 0
        next_length = None
        if self.racing:
            cap = max(p.race_iterations or 1, p.cma_max_iterations // 2)
            next_length = min(2 * length, cap) if racing and winners == 0 else p.race_iterations
        new_state = EANT2State(
            state.task,
            state.entropy,
            g + 1,
            population,
            evaluations,
            race_iterations=next_length,
        )
        metrics = {
            **population_metrics(new_state),
            **cma_metrics(everything),
            "exploited": float(len(exploit)),
            "raced": float(len({j.structure for j in first if j.raced})),
            "race_winners": float(winners),
            "race_iterations": float(length if racing else 0),
            **({"restarted": float(len(restart))} if p.restarts else {}),
        }
        if not isinstance(state.task, EpisodicTask):
            return new_state, metrics
        if done is None:
            return new_state, {**metrics, "solved": 0.0}
        solution, solved = done
        metrics |= solved
        new_state = dataclasses.replace(
            new_state, solution=solution, solved_metrics=tuple(metrics.items())
        )
        return new_state, metrics

    # -- the rounds ---------------------------------------------------------------------------

    def _first_round(
        self,
        state: EANT2State,
        children: Sequence[Genome],
        origins: Sequence[Individual | None],
        exploit: Sequence[Individual],
        race: int | None,
        restart: Sequence[Individual] = (),
    ) -> list[_Job]:
        """Children (raced for ``race`` iterations, or run in full), the improving individuals
        run on, then the ``restart`` individuals' fresh runs (full runs, selected as children);
        job ``i * runs + r`` is child ``i``'s run ``r``, as in the paper's rule."""
        runs = self.params.cma_runs_per_child
        racing = race is not None
        settings = self.full
        if race is not None:
            settings = dataclasses.replace(self.cma, max_iterations=race, keep_distribution=True)
        jobs: list[_Job] = []
        for i, (child, origin) in enumerate(zip(children, origins, strict=True)):
            covariance = self._start(child, origin)
            run_settings, raced = settings, racing
            if self._fresh(child, origin):
                child = child.with_weights(np.zeros(len(child.weights)))
                covariance, run_settings, raced = None, self.full, False
            for r in range(runs):
                seed = job_seed(state.entropy, state.generation, i * runs + r)
                if r == self.params.inherit_runs and self.params.inherit and origin is not None:
                    covariance = None  # the child's other runs: wide_sigma on every weight
                    run_settings = dataclasses.replace(settings, sigma0=self.params.wide_sigma)
                job = OptimiseJob(child, seed, run_settings, state.generation, i, r, covariance)
                jobs.append(_Job(job, "child", origin, i, raced))
        base = len(children) * runs
        for k, ind in enumerate(exploit):
            seed = job_seed(state.entropy, state.generation, base + k)
            job = OptimiseJob(
                ind.genome, seed, self.full, state.generation, len(children) + k, 0, ind.covariance
            )
            jobs.append(_Job(job, "exploit", ind, len(children) + k))
        base += len(exploit)
        for k, ind in enumerate(restart):
            seed = job_seed(state.entropy, state.generation, base + k)
            fresh = ind.genome.with_weights(np.zeros(len(ind.genome.weights)))
            index = len(children) + len(exploit) + k
            job = OptimiseJob(fresh, seed, self.full, state.generation, index, 0)
            jobs.append(_Job(job, "child", ind, index))
        return jobs

    def _fresh(self, child: Genome, origin: Individual | None) -> bool:
        """Whether ``child`` is searched from scratch (``fresh_memory``: it has new memory)."""
        if not self.params.fresh_memory or origin is None:
            return False
        return child.count("recurrent") > origin.genome.count("recurrent")

    def _race_length(self, state: EANT2State) -> int:
        """This generation's race length (``race_iterations``, doubled after a generation
        without a won race)."""
        if state.race_iterations is not None:
            return state.race_iterations
        return self.params.race_iterations or 0

    def _second_round(
        self, state: EANT2State, first: Sequence[_Job], results: Sequence[CMAESResult], race: int
    ) -> list[_Job]:
        """Each raced child whose best race beat its parent, run on from where the race ended
        for the rest of the iteration cap."""
        p = self.params
        remaining = dataclasses.replace(self.full, max_iterations=p.cma_max_iterations - race)
        jobs: list[_Job] = []
        for structure, (job, result) in self._best_runs(first, results, "child").items():
            parent = job.origin
            assert parent is not None
            if not job.raced:  # a restart: a full run already
                continue
            threshold = parent.fitness + p.race_margin * abs(parent.fitness)
            if not result.fitness > threshold or result.stop_reason == STD_TOL:
                continue
            genome = job.job.genome.with_weights(result.weights)
            seed = job_seed(state.entropy, state.generation, structure, second_round=True)
            run = OptimiseJob(
                genome, seed, remaining, state.generation, structure, 0, result.covariance
            )
            jobs.append(_Job(run, "child", parent, structure))
        return jobs

    @staticmethod
    def _best_runs(
        jobs: Sequence[_Job], results: Sequence[CMAESResult], kind: str
    ) -> dict[int, tuple[_Job, CMAESResult]]:
        """Per structure of ``kind``, its best run (ties: the earlier run)."""
        best: dict[int, tuple[_Job, CMAESResult]] = {}
        for job, result in zip(jobs, results, strict=True):
            if job.kind != kind:
                continue
            held = best.get(job.structure)
            if held is None or result.fitness > held[1].fitness:
                best[job.structure] = (job, result)
        return best

    def _start(self, child: Genome, origin: Individual | None) -> np.ndarray | None:
        """The covariance a child's first run starts from (None: ``sigma0`` on every weight)."""
        p = self.params
        if origin is None or (not p.inherit and p.step_sizes == "uniform"):
            return None
        inherited = origin.covariance if p.inherit else None
        if p.inherit and inherited is None and p.step_sizes == "uniform":
            return None
        return child_covariance(
            child,
            gene_origin(origin.genome, child),
            p.cma_sigma0,
            inherited,
            p.step_sizes,
            p.step_relative,
            p.inherit_min_std,
        )

    def _select(
        self,
        state: EANT2State,
        carried: Sequence[Individual],
        rounds: Sequence[tuple[Sequence[_Job], Sequence[CMAESResult]]],
    ) -> tuple[Individual, ...]:
        """The new population: the carried parents (those run on replaced by their result)
        and every child with its last round's best run, selected as by the paper's rule."""
        final: dict[tuple[str, int], tuple[_Job, CMAESResult]] = {}
        for jobs, results in rounds:
            for kind in ("child", "exploit"):
                for structure, pair in self._best_runs(jobs, results, kind).items():
                    final[(kind, structure)] = pair
        updated = {
            id(job.origin): self._individual(job, result)
            for (kind, _), (job, result) in final.items()
            if kind == "exploit"
        }
        parents = [updated.get(id(ind), ind) for ind in carried]
        children = []
        for (kind, _), (job, result) in sorted(final.items(), key=lambda kv: kv[0][1]):
            if kind != "child" or job.raced:  # a lost race: the child showed nothing new
                continue
            child = self._individual(job, result)
            if self.params.similarity == "ancestry":
                origin, genome = job.origin, job.job.genome
                same = origin is not None and origin.genome is genome
                ancestry = origin.ancestry if same else ancestry_of(genome, origin)  # type: ignore[union-attr]
                child = dataclasses.replace(child, ancestry=ancestry)
            children.append(child)
        p = self.params
        return select(
            [*parents, *children],
            size=p.population_size,
            max_copies=p.max_copies,
            max_similar=p.max_similar,
            similarity=p.similarity,
        )

    def _individual(self, job: _Job, result: CMAESResult) -> Individual:
        """The individual a run made: its weights, fitness, final distribution and (with
        ``continue_improving``) whether it was still improving: stopped by the cap (not by
        stagnation or the std rule; not a race) with a gain over the run above the stagnation
        tolerance (which a run shorter than the stagnation window could not show)."""
        genome = job.job.genome.with_weights(result.weights)
        p = self.params
        gain = result.fitness - result.start_fitness
        improving = (
            p.continue_improving
            and not job.raced
            and result.stop_reason == MAX_ITERATIONS
            and gain > p.cma_stagnation_tol * abs(result.fitness)
        )
        return Individual(genome, result.fitness, covariance=result.covariance, improving=improving)

    def _solved_in(
        self,
        state: EANT2State,
        jobs: Sequence[_Job],
        results: Sequence[CMAESResult],
        before: int,
    ) -> tuple[Individual, Metrics] | None:
        """The first job of the round (in job order) that passed the success test, as the
        solution and its metrics; ``before``: evaluations before this round."""
        task = state.task
        if not isinstance(task, EpisodicTask):
            return None
        first = next((j for j, r in enumerate(results) if r.stop_reason == SOLVED), None)
        if first is None:
            return None
        result = results[first]
        genome = jobs[first].job.genome.with_weights(result.weights)
        replay = task.replay(compile(genome), genome.weights)
        to_solve = before + sum(r.evaluations for r in results[:first]) + result.evaluations
        return Individual(genome, result.fitness), {
            **{k: v for k, v in replay.items() if k not in ("fitness", "solved")},
            "solved": 1.0,
            "evaluations_to_solve": float(to_solve),
        }


def _check_int(name: str, value: object, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"AdaptiveParams.{name} must be an integer >= {low}, got {value!r}")
