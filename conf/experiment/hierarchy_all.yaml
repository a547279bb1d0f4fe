# @package _global_
# Scene-graph hierarchy table: row d) with the exploitation gain over the object, region and floor levels.
name: hierarchy_all
defaults:
  - imagine_explore
  - _self_
agent:
  frontier:
    exploitation:
      levels: [object, region, floor]
