# Any OpenAI-compatible server: vLLM (`vllm serve Qwen/Qwen2.5-VL-7B-Instruct`), llama.cpp (`llama-server`),
# LM Studio, a proxy. Set model to `openai/<the name the server serves>` and api_base to its /v1 URL; name the
# key's environment variable in api_key_env if the server wants one.
model: openai/Qwen/Qwen2.5-VL-7B-Instruct
api_base: http://localhost:8000/v1
api_key_env: null
temperature: 0.0
max_tokens: 1024
timeout_s: 120.0
deadline_s: 240.0  # a first call also loads the model
retries: 2
backoff_s: 1.0
backoff_max_s: 20.0
calls_per_episode: 100
seconds_per_episode: 1800.0
input_usd_per_million_tokens: 0.0  # self-hosted: set a price to account GPU time, if you like
output_usd_per_million_tokens: 0.0
json_mode: true
cache: read_write
cache_path: runs/llm_cache.sqlite
