# @package _global_
# Scene-graph hierarchy table: row d) with the exploitation gain over the region and floor levels.
name: hierarchy_region_floor
defaults:
  - imagine_explore
  - _self_
agent:
  frontier:
    exploitation:
      levels: [region, floor]
