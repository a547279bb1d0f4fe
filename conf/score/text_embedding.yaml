# all-MiniLM-L6-v2 similarity of the node's label and the target (pip install 'sgnav[embed]'). Offline.
name: text_embedding
template: "a {label}"
device: cpu
