import numpy as np
import pytest

from dcct.errors import DcctError
from dcct.train.run_logs import CsvLog, RunLogger, read_rows

FIELDS = ["step", "success", "return"]


def test_header_is_written_once(tmp_path):
    path = tmp_path / "eval.csv"
    with CsvLog(path, FIELDS) as log:
        log.append({"step": 1000, "success": 0.5, "return": -20.0})
    with CsvLog(path, FIELDS) as log:  # reopened: appends, no second header
        log.append({"step": 2000, "success": 0.75})
        assert log.rows() == [
            {"step": "1000", "success": "0.5", "return": "-20.0"},
            {"step": "2000", "success": "0.75", "return": ""},  # a missing field stays empty
        ]
    lines = path.read_text().splitlines()
    assert lines == ["step,success,return", "1000,0.5,-20.0", "2000,0.75,"]
    assert read_rows(path) == log.rows()
    with pytest.raises(DcctError, match="not found"):
        read_rows(tmp_path / "missing.csv")


def test_truncate_after_drops_later_rows_and_appending_continues(tmp_path):
    path = tmp_path / "train.csv"
    with CsvLog(path, FIELDS) as log:
        for step in range(100, 700, 100):
            log.append({"step": step, "success": step / 1000})
    # Killed after step 600; the checkpoint was at step 400.
    with CsvLog(path, FIELDS) as log:
        assert log.truncate_after(400) == 2
        assert not path.with_name("train.csv.tmp").exists()
        for step in range(500, 800, 100):
            log.append({"step": step, "success": 0.0})
        steps = [int(r["step"]) for r in log.rows()]
    assert steps == [100, 200, 300, 400, 500, 600, 700]
    assert path.read_text().count("step,") == 1


def test_a_partial_last_line_is_dropped_on_reopen(tmp_path):
    path = tmp_path / "eval.csv"
    path.write_text("step,success,return\n100,0.5,-3.0\n200,0.")  # killed mid-row
    with CsvLog(path, FIELDS) as log:
        log.append({"step": 200, "success": 0.25, "return": -1})
        assert [r["step"] for r in log.rows()] == ["100", "200"]
        assert log.rows()[1]["success"] == "0.25"


def test_truncation_drops_damaged_rows(tmp_path):
    path = tmp_path / "eval.csv"
    path.write_text("step,success,return\n100,0.5,-3.0\nxx,0.1,1\n150,1,2,3,4\n200,0.7,-1.0\n")
    with CsvLog(path, FIELDS) as log:
        assert log.truncate_after(1000) == 2
        assert [r["step"] for r in log.rows()] == ["100", "200"]


def test_header_mismatch_is_an_error(tmp_path):
    path = tmp_path / "eval.csv"
    CsvLog(path, FIELDS).close()
    with pytest.raises(DcctError, match=r"header \['step', 'success', 'return'\] does not match"):
        CsvLog(path, ["step", "success"])


def test_a_log_from_older_code_gains_the_new_columns(tmp_path):
    path = tmp_path / "train.csv"
    path.write_text("step,success\n100,0.5\n200,0.")  # written before "return" existed, killed mid-row
    with CsvLog(path, FIELDS) as log:
        log.append({"step": 200, "success": 0.25, "return": -1})
    assert path.read_text().splitlines() == ["step,success,return", "100,0.5,", "200,0.25,-1"]
    path.write_text(path.read_text() + "300,0.")
    with pytest.raises(DcctError, match="does not match"):  # a new column anywhere but the end: refused
        CsvLog(path, ["step", "extra", "success", "return"])
    assert path.read_text().endswith("\n300,0.")  # and a refused log is left as it was


def test_unknown_field_is_an_error(tmp_path):
    with CsvLog(tmp_path / "eval.csv", FIELDS) as log:
        with pytest.raises(DcctError, match="unknown field 'sucess'"):
            log.append({"step": 1, "sucess": 1.0})
        assert log.rows() == []


def test_fields_must_be_unique_and_truncation_needs_step(tmp_path):
    with pytest.raises(DcctError, match="listed twice"):
        CsvLog(tmp_path / "a.csv", ["step", "x", "x"])
    with CsvLog(tmp_path / "b.csv", ["x"]) as log:
        with pytest.raises(DcctError, match="no 'step' column"):
            log.truncate_after(3)


def _scalars(tb_dir, tag):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tb_dir))
    acc.Reload()
    return [(e.step, round(e.value, 6)) for e in acc.Scalars(tag)]


def test_run_logger_writes_csvs_and_tensorboard_and_resumes_cleanly(tmp_path):
    run = tmp_path / "run"
    with RunLogger(run, eval_fields=["success", "success_any"], train_fields=["critic_loss"]) as logger:
        for step in (1000, 2000, 3000):
            logger.log_eval(step, {"success": step / 10000, "success_any": np.float32(0.5)})
            logger.log_train(step, {"critic_loss": 1.0})
    assert list((run / "tb").glob("events.out.tfevents.*"))
    assert (run / "eval.csv").read_text().splitlines()[0] == "step,success,success_any"

    # Killed after step 3000; the last checkpoint was at step 2000.
    with RunLogger(run, ["success", "success_any"], ["critic_loss"], resume_step=2000) as logger:
        assert [r["step"] for r in logger.eval.rows()] == ["1000", "2000"]
        assert [r["step"] for r in logger.train.rows()] == ["1000", "2000"]
        logger.log_eval(3000, {"success": 0.9, "success_any": 1.0})
    assert [(r["step"], r["success"]) for r in logger.eval.rows()] == [
        ("1000", "0.1"),
        ("2000", "0.2"),
        ("3000", "0.9"),
    ]
    # TensorBoard dropped the first session's step-3000 event (purge_step=2001).
    assert _scalars(run / "tb", "eval/success") == [(1000, 0.1), (2000, 0.2), (3000, 0.9)]
    assert _scalars(run / "tb", "eval/success_any") == [(1000, 0.5), (2000, 0.5), (3000, 1.0)]


def test_a_fresh_run_refuses_a_used_directory(tmp_path):
    with RunLogger(tmp_path, ["success"], ["loss"], tensorboard=False) as logger:
        logger.log_train(10, {"loss": 0.5})
    with pytest.raises(DcctError, match="already holds logs"):
        RunLogger(tmp_path, ["success"], ["loss"], tensorboard=False)


def test_run_logger_rejects_unknown_fields(tmp_path):
    with RunLogger(tmp_path, ["success"], ["loss"], tensorboard=False) as logger:
        with pytest.raises(DcctError, match="unknown field 'loss'"):
            logger.log_eval(1, {"loss": 1.0})
    assert not (tmp_path / "tb").exists()


def test_a_resume_in_the_same_second_is_read_after_the_session_it_follows(tmp_path):
    from tensorboard.summary.writer import event_file_writer

    # The first session's file gets the process's counter 9 and the resume's 10, which sorts first by
    # name within one second; the logger must wait for the next second.
    event_file_writer._global_uid._value = 9
    run = tmp_path / "run"
    with RunLogger(run, ["success"], ["critic_loss"]) as logger:
        for step in (1000, 2000, 3000):
            logger.log_eval(step, {"success": step / 10000})
    with RunLogger(run, ["success"], ["critic_loss"], resume_step=2000) as logger:
        logger.log_eval(3000, {"success": 0.9})
    names = sorted(p.name for p in (run / "tb").glob("events.out.tfevents.*"))
    assert [name.split(".")[-1] for name in names] == ["9", "10"]
    assert _scalars(run / "tb", "eval/success") == [(1000, 0.1), (2000, 0.2), (3000, 0.9)]
