# The default experiment: SGImagineNav with offline plugins (module ablation row e): the hierarchical scene graph,
# commonsense imagination, both information gains fused by the threshold fallback, and a goal verifier; on the
# embedded simulator, tracked in runs/mlflow.db. `experiment=baseline` is the vanilla baseline (row a).
# One choice per component kind; `sgnav <kind>=<name>` swaps a component, `sgnav plugins` lists the names.
defaults:
  - env: proc_house
  - agent: sgnav
  - detector: sim_semantic
  - captioner: cooccurrence
  - score: cooccurrence
  - predictor: cooccurrence
  - verifier: confidence
  - fusion: fallback
  - planner: fmm
  - tracking: mlflow
  - _self_
  - experiment: null  # after _self_: a preset's values (name, components) override the ones here

name: default  # groups the runs of one experiment under runs/<name>/ and names its MLflow experiment
seed: 0
artifact_episodes: 3  # the first N episodes of a job save artifacts under <run_dir>/artifacts/<episode_id>/: scene graph JSON, BEV images, the episode's picture and video (measures.pictures)

measures:  # the columns of results.jsonl, by registered measure name: `+measures.<name>={}` adds one, `~measures.<name>` drops one
  habitat: {}  # success, spl, soft_spl, distances, steps (habitat-lab definitions)
  failure_diagnosis:
    near_goal_distance: 1.0  # [m] a failed STOP this close to a goal view point is stop_off_viewpoint
  model_usage: {}  # time per module, model calls, tokens, cost, fallbacks
  caption_quality: {}  # region caption R@K / P@K against the env's ground truth (observed; with predictions)
  prediction_quality: {}  # how often an imagined room type was right once its area was observed
  verifier_quality:  # the verifier's precision / recall against the env's ground truth
    match_distance: 0.75  # [m] a candidate this close to a real goal object's box is one
  agent_report: {}  # the agent's counters (stop reason, frontiers given up, ...)
  floor_change_stage: {}  # cross-floor episodes: never saw a stair / saw, never tried / tried, never climbed / climbed, not found
  pictures:  # episode.png and episode.gif of the first artifact_episodes episodes; no columns
    picture: true  # a panel per floor: trajectory, scene graph, imagined regions, chosen frontiers, start, goal
    video: true  # the first-person frame beside the map as it grew, step by step
    scale: 2  # [pixels per map cell] of the picture
    video_height: 240  # [pixels]
    video_fps: 8.0
    video_stride: 1  # [steps] per video frame

episodes:
  limit: null  # run only the first N episodes of the split (after sharding)
  shard: "0/1"  # "i/n": this job runs episodes i, i+n, i+2n, ... of the split
  ids: []  # run only these episode ids (empty: all)

hydra:
  callbacks:  # Hydra instantiates callbacks only by import path; users need not write this
    sweep:  # before the first job: the sweep's one name, folder and experiment, whatever its presets set (sgnav.sweep)
      _target_: sgnav.sweep.SweepCallback
    sweep_report:  # when a multirun ends, its parent MLflow run gets the variants' table and charts
      _target_: sgnav_plugins.tracking.SweepReportCallback
  help:
    app_name: sgnav
    header: "sgnav: zero-shot object-goal navigation experiments. Choose components by name (detector=sim_semantic),\nchange values (detector.noise=off), sweep with -m. `sgnav plugins` lists the registered components.\n"
    footer: "Results: runs/<name>/<overrides>/results.jsonl; compare: sgnav report --experiment <name>; MLflow UI: mlflow ui --backend-store-uri sqlite:///runs/mlflow.db, then /#/experiments/<id>/runs?viewStateShareKey=sgnav&workflowType=machine_learning\n"
  hydra_logging:  # Hydra's own lines (a multirun's job overrides) pass the same redaction as the jobs' logs
    filters:
      redact: {"()": sgnav.secrets.RedactingFilter}
    handlers:
      console: {filters: [redact]}
  job_logging:
    filters:  # every line on the console and in sgnav.log: key values and URL credentials removed
      redact: {"()": sgnav.secrets.RedactingFilter}
    handlers:
      console: {filters: [redact]}
      file: {filters: [redact]}
    loggers:  # MLflow's database migrations are chatty at INFO
      alembic: {level: WARNING}
      mlflow.store.db.utils: {level: WARNING}
  run:  # runs/<name>/<overrides>: the same command resumes the same run
    dir: runs/${name}/${sgnav_run_name:${hydra:overrides.task},${hydra:job.config.override_dirname.exclude_keys}}
  sweep:
    dir: runs/${name}/multirun
    subdir: ${sgnav_run_name:${hydra:overrides.task},${hydra:job.config.override_dirname.exclude_keys}}
  job:
    name: sgnav
    chdir: false
    config:
      override_dirname:
        exclude_keys: [name, ablation, tracking, tracking.uri, tracking.experiment, hydra.verbose]
