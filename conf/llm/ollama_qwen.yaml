# A local Ollama server (`ollama pull qwen2.5vl:7b`; the paper's pipeline ran Qwen2.5-7B). No key, no cost.
model: ollama_chat/qwen2.5vl:7b
api_base: http://localhost:11434
api_key_env: null
temperature: 0.0
max_tokens: 1024
timeout_s: 120.0  # a local 7B model on a laptop GPU answers in seconds, on a CPU in minutes
deadline_s: 240.0  # a first call also loads the model
retries: 1
backoff_s: 1.0
backoff_max_s: 20.0
calls_per_episode: 100
seconds_per_episode: 1800.0
input_usd_per_million_tokens: 0.0
output_usd_per_million_tokens: 0.0
json_mode: true
cache: read_write
cache_path: runs/llm_cache.sqlite
