# No semantic information: every node scores 0 (the geometric ablation).
name: none
