"""A run: build a scene, step it, write outputs every output interval, checkpoint every N steps,
and resume from the last checkpoint so the resumed trajectory equals the uninterrupted one bit for
bit.

    Run("scene.toml", "out/").run()                 # fresh run (clears old outputs in out/)
    Run("scene.toml", "out/", resume=True).run()    # continue from out/checkpoint.twck

Outputs happen at steps that are multiples of the output interval (in steps), and once more at the
end when the end is not such a step. That last output is provisional: the final checkpoint is taken
before it, so a resumed run drops it and the series stays the same as an uninterrupted run's.
Nothing is written before the scene has been validated and built.
"""
from __future__ import annotations

import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from tetwear.run.checkpoint import FILE_NAME as CHECKPOINT_NAME, read_checkpoint, write_checkpoint
from tetwear.errors import InputError, Raw, StabilityError
from tetwear.fsutil import atomic_write_text
from tetwear.model.walls.base import wall_type_of
from tetwear.run.output import OutputWriter, remove_outputs
from tetwear.run.progress import Progress, next_chunk
from tetwear.model.scene import Scene, SceneSimulation, check_threads
from tetwear.model.stability import Monitor

# 2: a meshed wall's vertices (and a surface wall's offsets) are held in its body frame, which keeps
# the placement's rotation out of them: a version-1 checkpoint of a rotated wall would resume with
# its wear applied in the wrong frame, so it is refused.
# 3: the walls' extrapolated-debris terms (service-life runs) are part of their state.
STATE_VERSION = 3


class Run:
    def __init__(self, scene, out_dir, *, resume: bool = False, quiet: bool = False,
                 threads: int | None = None, until: float | None = None, stream=None):
        self._log = None   # first: __del__ closes it, also after a refused argument below
        self.scene = scene if isinstance(scene, Scene) else Scene.from_toml(scene)
        self.out = Path(out_dir)
        self.resume = resume
        self.quiet = quiet
        if threads is not None:   # checked before anything is written: OpenMP would abort mid-run
            check_threads(threads, "--threads", "value")
        else:
            check_threads(self.scene.simulation["threads"], self.scene.file, "simulation.threads")
        self.threads = threads if threads is not None else self.scene.simulation["threads"]
        if until is not None and not until > 0:
            raise InputError("--until", "value", "a time > 0 in s", until)
        self.end_time = until if until is not None else self.scene.simulation["end_time_s"]
        self.stream = stream if stream is not None else sys.stderr
        self.model: SceneSimulation | None = None
        self.outputs_written = 0
        self._events_logged: list[int] = []
        self._service = None        # the service-life driver of a [wear.extrapolation] scene
        self._ckpt_path: Path | None = None

    # --- public ----------------------------------------------------------------------------------
    def run(self) -> SceneSimulation:
        scene = self.scene
        end_step = scene.end_step(self.end_time)
        out_every = scene.output_every_steps()
        ckpt_every = scene.output["checkpoint_every_steps"]
        ckpt_path = self.out / CHECKPOINT_NAME
        self._ckpt_path = ckpt_path

        state = None
        if self.resume:
            if not ckpt_path.is_file():
                raise InputError(self.out, "--resume", f"a folder with {CHECKPOINT_NAME} from an earlier run",
                                 Raw("no checkpoint"), "run without --resume to start afresh")
            state, engine_state = read_checkpoint(ckpt_path)
            self._check_compatible(state, ckpt_path)

        model = scene.build(threads=self.threads)   # all validation and building before any write
        self.model = model
        if state is not None:
            try:
                model.sim.load_state(engine_state)
            except (RuntimeError, ValueError) as e:
                raise InputError(ckpt_path, "state", "a checkpoint of this scene", Raw(str(e))) from None

        self.out.mkdir(parents=True, exist_ok=True)
        writer = OutputWriter(self.out, model)
        if scene.service_life is not None:   # stamps the outputs with service time from the first
            from tetwear.run.service_life import ServiceLifeDriver
            self._service = ServiceLifeDriver(self, model, writer, self.end_time)
            writer.clock = self._service.output_clock
            writer.extra_columns = self._service.output_columns
            if state is not None:
                self._service.load(state["service_life"])
        if state is None:
            remove_outputs(self.out, 0)
            ckpt_path.unlink(missing_ok=True)
            self._open_log("w")
            atomic_write_text(self.out / "scene.resolved.toml", scene.resolved_toml())
            self._events_logged = [0] * len(model.walls)
            self._note(f"start {scene.name}: dt {model.sim.dt:.6g} s, {end_step} steps to t = {self.end_time:g} s, "
                       f"threads {self.threads}")
            writer.write(0)
        else:
            self._open_log("a")
            writer.truncate(state["output_times"], state["csv_rows"])
            self._events_logged = list(state.get("events_logged", [0] * len(model.walls)))
            self._note(f"resume at step {state['step']} (t = {state['time']:.6g} s) towards t = {self.end_time:g} s")
        # tetwear.model.stability decides the stability warnings (`check --build` prints the same); the
        # scene says what of [output] it cannot honour.
        for text in model.stability_warnings + scene.output_warnings():
            self._note(f"warning: {text}", echo=True)
        monitor = Monitor(model)   # stops the run (StabilityError) before a bad state is written

        if scene.service_life is not None:
            self._run_service_life(model, writer, monitor, state)
        else:
            self._run_direct(model, writer, monitor, end_step, out_every, ckpt_every, ckpt_path)
        self.outputs_written = len(writer.times)
        if scene.output["sections"] or any(w.wearable for w in model.walls):
            from tetwear.post.plots import final_pictures   # worn profiles, removed volume (plots.py)
            for p in final_pictures(self.out, scene):
                self._note(f"picture {p.name}")
        self._close_log()
        return model

    def _run_direct(self, model, writer, monitor, end_step, out_every, ckpt_every, ckpt_path):
        scene = self.scene
        step = int(model.sim.step_count)
        # An accelerated wear run also shows the service it has worn (a x t at the scene's K).
        law = scene.wear_law() if any(w.wearable for w in model.walls) else None
        accelerated = law is not None and float(law.acceleration) != 1.0
        progress = Progress(float(model.sim.time), self.end_time, step, self.quiet, scene.name,
                            service_per_s=float(law.acceleration) if accelerated else None)
        wall0 = time.perf_counter()
        chunk = 1
        try:
            while step < end_step:
                targets = [end_step, (step // out_every + 1) * out_every, step + chunk, monitor.next_check(step)]
                if ckpt_every:
                    targets.append((step // ckpt_every + 1) * ckpt_every)
                n = min(targets) - step
                t0 = time.perf_counter()
                model.run_steps(n)
                step += n
                chunk = next_chunk(n, time.perf_counter() - t0, chunk)
                at_output = step % out_every == 0
                at_checkpoint = bool(ckpt_every) and step % ckpt_every == 0
                # the guards look at fixed steps, not at the ends of the wall-clock chunks
                if monitor.due(step) or at_output or at_checkpoint or step == end_step:
                    monitor.check()
                progress.update(float(model.sim.time), step)
                self._log_events()
                if at_output:
                    writer.write(len(writer.times))
                if at_checkpoint:
                    self._checkpoint(ckpt_path, writer)
        except StabilityError as e:
            self._stopped(progress, f"stopped: {e}")
            raise
        except KeyboardInterrupt:
            progress.close()
            if len(writer.stats.lines) == len(writer.times):   # not stopped inside an output
                # Stopped after the steps to an output but before it was written (Ctrl-C and SIGTERM
                # land between any two statements): write it now, as the loop would have, or the
                # resumed run, which starts after this step, would never write it.
                now = int(model.sim.step_count)
                if now % out_every == 0 and (not writer.times or writer.times[-1] != float(model.sim.time)):
                    monitor.check()
                    writer.write(len(writer.times))
                self._checkpoint(ckpt_path, writer)
            self._note(f"interrupted at step {int(model.sim.step_count)} (t = {float(model.sim.time):.6g} s); "
                       f"continue with --resume", echo=True)
            self._close_log()
            raise
        progress.close()
        self._checkpoint(ckpt_path, writer)
        if step % out_every != 0 and (not writer.times or writer.times[-1] != float(model.sim.time)):
            writer.write(len(writer.times))   # provisional: after the final checkpoint
        rate = (step - progress.step0) / max(time.perf_counter() - wall0, 1e-9)
        self._note(f"done at step {step} (t = {float(model.sim.time):.6g} s), {rate:,.0f} steps/s, "
                   f"{len(writer.times)} outputs")

    def _run_service_life(self, model, writer, monitor, state):
        """Windows and jumps to service_hours (tetwear.run.service_life). Checkpoints only at jumps: an
        interrupted or capped run resumes from the last one."""
        from tetwear.run.service_life import SimulatedTimeCap
        spec = self.scene.service_life
        driver = self._service
        progress = Progress(driver.service_h(), spec.service_s / 3600.0, int(model.sim.step_count), self.quiet,
                            self.scene.name, label="service", unit="h")
        driver.attach(monitor, progress)
        wall0 = time.perf_counter()
        try:
            driver.run(resumed=state is not None)
        except SimulatedTimeCap:
            progress.close()
            writer.write(len(writer.times))   # provisional: the last checkpoint is the last jump's
            self._note(f"stopped at the simulated-time cap t = {float(model.sim.time):.6g} s, service "
                       f"{driver.service_h():.6g} h of {spec.service_s / 3600:g} h; raise simulation.end_time_s "
                       f"(or --until) and continue with --resume", echo=True)
            return
        except StabilityError as e:
            self._stopped(progress, f"stopped: {e}")
            raise
        except KeyboardInterrupt:
            self._stopped(progress, f"interrupted at service {driver.service_h():.6g} h; continue with --resume "
                                    f"(from the last jump's checkpoint)", echo=True)
            raise
        progress.close()
        accepted = sum(1 for r in driver.log if r["accepted"])
        self._note(f"done at service {driver.service_h():.6g} h (t = {float(model.sim.time):.6g} s simulated, "
                   f"{accepted} jumps, {len(driver.log) - accepted} redone) in "
                   f"{time.perf_counter() - wall0:.1f} s, {len(writer.times)} outputs")

    # --- internals ---------------------------------------------------------------------------------
    def _runner_state(self, writer: OutputWriter) -> dict:
        sim = self.model.sim
        return {"version": STATE_VERSION, "step": int(sim.step_count), "time": float(sim.time),
                "output_times": list(writer.times), "csv_rows": len(writer.stats.lines),
                "scene_fingerprint": self.scene.fingerprint(), "threads": self.threads,
                "dt_s": float(sim.dt), "events_logged": list(self._events_logged),
                **({"service_life": self._service.state()} if self._service is not None else {})}

    def _checkpoint(self, path: Path, writer: OutputWriter):
        write_checkpoint(path, self._runner_state(writer), bytes(self.model.sim.save_state()))

    def _checkpoint_now(self, writer: OutputWriter):
        self._checkpoint(self._ckpt_path, writer)

    def _check_compatible(self, state: dict, path: Path):
        if state.get("version") != STATE_VERSION:
            raise InputError(path, "version", f"checkpoint format {STATE_VERSION}", state.get("version"))
        if state.get("scene_fingerprint") != self.scene.fingerprint():
            raise InputError(path, "scene", "the scene that wrote the checkpoint",
                             Raw("a scene that differs in more than end_time_s, threads or checkpoint cadence"),
                             "use the original scene or start afresh without --resume")
        if state.get("threads") != self.threads:
            self._warn_threads = (f"warning: the checkpoint was written with {state.get('threads')} threads, "
                                  f"resuming with {self.threads}: the trajectory will not be bitwise the same")
            print(self._warn_threads, file=self.stream)

    def _log_events(self):
        for i, w in enumerate(self.model.walls):
            wall_type = wall_type_of(w)
            lines = wall_type.events if wall_type is not None else None   # its own run-log text
            if lines is not None:
                ev = lines(w)
                for e in ev[self._events_logged[i]:]:
                    self._note(f"{self.model.wall_names[i]}: {e}")
                self._events_logged[i] = len(ev)

    def _stopped(self, progress, text: str, echo: bool = False):
        """A run that ends early: the bar closed, the reason in run.log (and on stderr if echo)."""
        progress.close()
        self._note(text, echo=echo)
        self._close_log()

    def _open_log(self, mode: str):
        self._log = open(self.out / "run.log", mode, encoding="utf-8")

    def _close_log(self):
        if self._log is not None:
            self._log.close()
            self._log = None

    def _note(self, text: str, echo: bool = False):
        if self._log is not None:
            stamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
            self._log.write(f"{stamp} {text}\n")
            self._log.flush()
        if echo:
            print(text, file=self.stream)

    def __del__(self):
        self._close_log()
