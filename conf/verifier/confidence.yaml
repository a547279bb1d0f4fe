# Evidence over views, offline: accept after enough confident detections from several places.
name: confidence
min_detections: 3  # the authors' code: more than 2 detections
min_views: 2  # seen from at least this many places (0.5 m bins)
min_mean_confidence: 0.6
reject_after: 6  # seen this often and still below min_mean_confidence: rejected (a look-alike)
