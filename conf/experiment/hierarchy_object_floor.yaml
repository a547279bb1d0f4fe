# @package _global_
# Scene-graph hierarchy table: row d) with the exploitation gain over the object and floor levels.
name: hierarchy_object_floor
defaults:
  - imagine_explore
  - _self_
agent:
  frontier:
    exploitation:
      levels: [object, floor]
