"""The wizard's back-end services: plain Python (no Qt), each testable on its own.

- `session_store.SessionStore`: the data folder, the subject, the session folder and its session.json
  (writing it, resuming an interrupted one, previous calibrations).
- `device_manager.DeviceManager`: the glove and tracker sources (simulator, replay, 5DT, marker files
  from the lab's software, LSL), switching, reconnecting, their problems, movement, markers seen.
- `marker_import.MarkerImporter`: files mode, a take's marker file from the lab's tracker software.
- `glove_check.GloveCheckState`: the glove check before the first take.
- `take_recorder.TakeRecorder`: the protocol's steps and their takes: recording on the sources' clock,
  take naming, stop/cancel, the quality gate and its trial angles.
- `live_view.LiveView`: the live angle estimator and the worker that refreshes its geometry.
- `processing.Processing`: the pipeline run (progress, cancel), export, verdict, warnings, report path.
- `try_live.LiveOutputs`: "Try it live" and the LSL angle stream on the exported calibration.

`handcal.app.controller.WizardController` builds one of each and wires them together; the pages call them as
its attributes (`controller.devices`, `controller.takes`, ...), and it for the few steps that change two or more.
"""
