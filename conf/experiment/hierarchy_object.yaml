# @package _global_
# Scene-graph hierarchy table: row d) with the exploitation gain over the object levels.
name: hierarchy_object
defaults:
  - imagine_explore
  - _self_
agent:
  frontier:
    exploitation:
      levels: [object]
