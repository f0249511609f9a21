from lerobot_dextac.experiments.plan import plan_suite
from lerobot_dextac.experiments.report import _suite_costs_section


def test_each_suite_a_run_holds_is_costed_by_the_summed_wall_time_of_its_stages(tmp_path):
    sp = plan_suite("ablation_zero_shot", "smoke", tmp_path)
    names = [st.name for st in sp.stages]
    # Every stage but the 20 mL evals took 60 s on one CPU; the w/o Tactile's training ran on another.
    records = {n: {"wall_s": 60.0, "versions": {"cpu": "CPU A, 2 cores, AVX2"}} for n in names if "20ml" not in n}
    records["train_no_tactile"]["versions"]["cpu"] = "CPU B, 2 cores, AMX bf16"
    rows = {line.split("|")[1].strip(): line for line in _suite_costs_section(sp, records) if line.startswith("| `")}
    # The suites whose every stage this run plans (data_efficiency's are not all here, so it has no row);
    # DexTac's network serves w/o CoP too: two trainings.
    assert set(rows) == {"`ablation`", "`zero_shot`", "`ablation_zero_shot`"}
    n_all, n_20 = len(names), sum("20ml" in n for n in names)
    assert f"| {n_all - n_20} of {n_all} (2 trainings) | {n_all - n_20} min |" in rows["`ablation_zero_shot`"]
    assert rows["`ablation_zero_shot`"].endswith("| CPU A, 2 cores, AVX2; CPU B, 2 cores, AMX bf16 |")
    zero_shot = [st.name for st in plan_suite("zero_shot", "smoke", tmp_path).stages]
    assert f"| {len(zero_shot) - 3} of {len(zero_shot)} " in rows["`zero_shot`"]  # its three 20 mL evals not done
