# habitat-lab's habitat.Env: its ObjectNav task, sensors and measures (success, spl, softspl, distance_to_goal are
# the row's metrics; sgnav's own beside them as sgnav_* check columns). Needs habitat-lab (README: env=habitat).
# Real scenes (HM3D, MP3D, HSSD) need habitat-sim; proc_house episodes (`sgnav episodes --out FILE`) run on
# ProcHouseSim-v0: `sgnav env=habitat env.data_path=FILE`.
name: habitat
config_path: benchmark/nav/objectnav/objectnav_hm3d.yaml  # a habitat-lab config (inside habitat-lab's config folder, or a file)
overrides: []  # habitat-lab values in Hydra syntax: env.overrides="['habitat.environment.max_episode_steps=100']"
data_path: ""  # the dataset file ({split} is replaced); "" keeps the habitat config's (HM3D: data/datasets/objectnav/hm3d/v1/{split}/{split}.json.gz)
scenes_dir: ""  # "" keeps the habitat config's (data/scene_datasets)
split: "val"
simulator: auto  # auto | habitat_sim | proc_house (auto: ProcHouseSim-v0 when every scene is a proc_house scene)
pose: agent_state  # agent_state (world pose with height, as the authors' code) | gps_compass (start frame, no height)
categories: []  # only episodes of these goal categories (empty: all)
resolution: ""  # "WxH" of every camera sensor; "" keeps the config's (HM3D: 640x480)
